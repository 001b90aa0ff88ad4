// prostasim-plan: the needle insertion that puts the simulated tip on each target's simulated
// (deformed) position: entry offset on the guide, tilt, depth (and bevel), planned by
// Levenberg-Marquardt on the project's insertion model (docs/planning.md).
//   prostasim-plan --model model/model.json --scenario insertion --targets targets.csv --out-dir plan
// Targets: CSV target,x_mm,y_mm,z_mm (RAS) or a Slicer .mrk.json (LPS or RAS). Writes plan.json,
// plan.mrk.json, paths/*.vtu, fields/*.pvd and plan.png; on bad input nothing. With
// --execute plan.json instead of --targets: runs those plans unchanged on this model and scenario
// (e.g. the twin's truth) and writes execution.json (the tip's error against each target there).
#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "prostasim/pipeline/timing.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/planning/insertion_planner.hpp"
#include "prostasim/planning/plan_execution.hpp"
#include "prostasim/planning/plan_output.hpp"
#include "prostasim/planning/planning_targets.hpp"
#include "prostasim/scenario/scenario_model.hpp"

#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;
using namespace prostasim::planning;

int main(int argc, char** argv) {
  return pipeline::run_stage("plan", [&] {
    pipeline::Stopwatch wall;
    // 1. Options.
    CLI::App app{"Plan needle insertions that reach targets despite tissue deformation and needle bending"};
    std::string model_path, scenario = "insertion", scenario_file, targets_path, execute_path, out_dir;
    PlanOutputOptions output;
    app.add_option("--model", model_path, "model.json (prostasim-materials, or a diagnosis' model_corrected.json)")
        ->required();
    app.add_option("--scenario", scenario, "bundled scenario name (data/scenarios/NAME.json)");
    app.add_option("--scenario-file", scenario_file, "scenario file with an optional \"planning\" section");
    auto* targets_option = app.add_option("--targets", targets_path, "targets: CSV (target,x_mm,y_mm,z_mm RAS) or .mrk.json");
    app.add_option("--execute", execute_path, "run the plans of this plan.json instead of planning")
        ->excludes(targets_option);
    app.add_option("--out-dir", out_dir, "folder for plan.json, plan.mrk.json, paths/, fields/, plan.png")->required();
    app.add_option("--field-every", output.field_every_steps, "tissue field VTU every N steps (0 = none)")
        ->check(CLI::NonNegativeNumber);
    app.add_flag("!--no-figures", output.figures, "skip the matplotlib figure");
    stages::parse_stage_options(app, argc, argv);
    if (targets_path.empty() && execute_path.empty()) throw pipeline::UsageError("give --targets FILE (or --execute plan.json)");
    const fs::path scenario_path =
        scenario_file.empty() ? fs::path(pipeline::data_dir()) / "scenarios" / (scenario + ".json") : fs::path(scenario_file);
    if (scenario_file.empty() && !fs::exists(scenario_path))
      throw pipeline::UsageError(fmt::format("unknown scenario \"{}\" (no {})", scenario, scenario_path.string()));
    const PlanningScenario planning = read_planning_scenario(scenario_path);
    pipeline::print_effective_options("plan", {{"model", model_path},
                                     {"scenario_file", scenario_path.string()},
                                     {"targets", targets_path},
                                     {"execute", execute_path},
                                     {"out_dir", out_dir},
                                     {"field_every", output.field_every_steps},
                                     {"figures", output.figures},
                                     {"planning", to_json(planning.planning)}});

    // 2. Model, targets (all checked before anything is planned or written), forward model.
    pipeline::print_step("plan", 2, "Read the model and the targets; set up the insertion model");
    const scenario::ScenarioModel model = scenario::read_scenario_model(model_path);
    if (!execute_path.empty()) {
      const std::vector<PlannedInsertion> plans = read_plan_file(execute_path);
      PlanningForward forward(model, planning);
      nlohmann::json report = to_json(execute_plans(forward, plans));
      report["inputs"] = {{"model", model_path}, {"scenario_file", scenario_path.string()}, {"plan", execute_path}};
      fs::create_directories(out_dir);
      pipeline::write_json_atomic(fs::path(out_dir) / "execution.json", report);
      std::cout << fmt::format("executed {} plans: rms error {:.4f} mm, max {:.4f} mm; wrote {}\n", plans.size(),
                               report["rms_error_mm"].get<double>(), report["max_error_mm"].get<double>(),
                               (fs::path(out_dir) / "execution.json").string());
      return;
    }
    const std::vector<PlanningTarget> targets = read_planning_targets(targets_path);
    PlanningForward forward(model, planning);
    for (const auto& t : targets) embed_target(model, forward.locator(), t, targets_path);
    std::cout << fmt::format("{} targets; model {} nodes, {} tetrahedra; set-up {:.2f} s\n", targets.size(),
                             model.mesh.nodes.size(), model.mesh.tets.size(), wall.seconds());
    for (const auto& organ : forward.missing_avoided_organs())
      std::cout << fmt::format("avoid: the model has no {} (nothing to keep clear)\n", organ);

    // 3. Plan every target.
    pipeline::print_step("plan", 3, "Plan the insertions");
    std::vector<PlanResult> results;
    for (const auto& t : targets) {
      results.push_back(plan_insertion(forward, t));
      const PlanResult& r = results.back();
      std::cout << fmt::format("{}: {} miss {:.3f} mm (straight line {:.3f} mm), {} iterations, {} runs, {:.2f} s{}\n",
                               t.name, r.status, r.miss_mm(), r.straight_miss_mm(), r.iterations, r.forward_runs,
                               r.seconds, r.binding.empty() ? "" : "; binding: " + r.binding.front());
    }

    // 4. Write plan.json, plan.mrk.json, paths, fields and the figure.
    pipeline::print_step("plan", 4, "Write plan.json, plan.mrk.json, paths, fields, plan.png");
    const double planning_s = wall.seconds();
    int reached = 0;
    for (const auto& r : results) reached += r.reached ? 1 : 0;
    nlohmann::json summary = {{"format", "prostasim-plan"},
                              {"inputs", {{"model", model_path}, {"scenario_file", scenario_path.string()}, {"targets", targets_path}}},
                              {"planning", to_json(planning.planning)},
                              {"missing_avoided_organs", forward.missing_avoided_organs()},
                              {"targets", results.size()},
                              {"reached", reached},
                              {"forward_runs", forward.runs()},
                              {"response_nodes", forward.response_nodes()},
                              {"setup_s", forward.setup_seconds()},
                              {"planning_wall_s", planning_s}};
    write_plan_outputs(out_dir, forward, results, summary, output);
    std::cout << fmt::format("reached {} of {} targets; wrote {} in {:.1f} s, peak {:.0f} MiB\n", reached,
                             results.size(), (fs::path(out_dir) / "plan.json").string(), wall.seconds(),
                             pipeline::peak_memory_mib());
  });
}
