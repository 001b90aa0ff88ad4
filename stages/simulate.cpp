// prostasim-simulate: a scenario (indentation: the guide presses the rectal wall; insertion: a
// needle through the guide, tip.csv and needle.csv besides; both: indentation+insertion) on a model.
//   prostasim-simulate --model model/model.json --scenario indentation
//                      --markers phantom/markers.csv --out-dir results/indentation
// Writes markers.csv, force.csv, fields.pvd (+ fields/*.vtu), .mrk.json, scene.mrml, summary.json.
#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/diagnosis/prediction_effects_output.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/scenario/scenario_model.hpp"
#include "prostasim/scenario/scenario_simulation.hpp"
#include "prostasim/scenario/simulation_output.hpp"

#include "guide_pose_options.hpp"
#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;
using namespace prostasim::fem;
using namespace prostasim::contact;
using namespace prostasim::scenario;
using namespace prostasim::diagnosis;

int main(int argc, char** argv) {
  return pipeline::run_stage("simulate", [&] {
    pipeline::Stopwatch wall;
    // 1. Options.
    CLI::App app{"Simulate a scenario (indentation) on a model from prostasim-materials"};
    std::string model_path, scenario = "indentation", scenario_file, markers_path, out_dir;
    std::string mode, formulation, trajectory_file;
    double time_step = 0.0, travel = std::numeric_limits<double>::quiet_NaN(), friction = -1.0;
    int vtu_every = -1;
    unsigned seed = 0;
    app.add_option("--model", model_path, "model file (model.json from prostasim-materials)")->required();
    app.add_option("--scenario", scenario, "bundled scenario name (data/scenarios/NAME.json)");
    app.add_option("--scenario-file", scenario_file, "scenario file (JSON); overrides --scenario");
    app.add_option("--markers", markers_path, "markers CSV (marker,x_mm,y_mm,z_mm), e.g. the phantom's");
    stages::GuidePoseOptions pose_options;
    stages::add_guide_pose_options(app, pose_options);
    app.add_option("--mode", mode, "dynamic, quasi-static or condensed")
        ->check(CLI::IsMember({"dynamic", "quasi-static", "condensed"}));
    app.add_option("--time-step", time_step, "time step in s (default: the scenario's)")
        ->check(CLI::PositiveNumber);
    app.add_option("--formulation", formulation, "linear, corotational or neo_hookean: the law of organs that name none (default: the model's element)")
        ->check(CLI::IsMember({"linear", "corotational"}));
    app.add_option("--travel-mm", travel, "guide travel in mm (default: the scenario's)");
    app.add_option("--trajectory", trajectory_file, "guide trajectory CSV (time_s,displacement_mm)");
    app.add_option("--friction", friction, "Coulomb friction coefficient guide-tissue (0 = none)")
        ->check(CLI::NonNegativeNumber);
    app.add_option("--vtu-every", vtu_every, "write the displacement field every N steps (0 = never)")
        ->check(CLI::NonNegativeNumber);
    app.add_option("--seed", seed, "random seed (the scenario has no random choices; recorded only)");
    app.add_option("--out-dir", out_dir, "output folder (default results/<scenario>)");
    stages::parse_stage_options(app, argc, argv);

    fs::path scenario_path = scenario_file.empty()
                                 ? fs::path(pipeline::data_dir()) / "scenarios" / (scenario + ".json")
                                 : fs::path(scenario_file);
    if (scenario_file.empty() && !fs::exists(scenario_path))
      throw pipeline::UsageError(fmt::format("unknown scenario \"{}\" (no {})", scenario, scenario_path.string()));
    ScenarioSettings settings = read_scenario_settings(scenario_path);
    pose_options.apply(settings);
    if (!mode.empty()) settings.mode = simulation_mode_from_string(mode);
    if (time_step > 0.0) settings.time_step_s = time_step;
    if (!formulation.empty()) settings.formulation = element_formulation_from_string(formulation);
    if (!std::isnan(travel)) settings.guide.distance_mm = travel;
    if (!trajectory_file.empty()) settings.guide.trajectory_file = fs::absolute(trajectory_file).string();
    if (friction >= 0.0) settings.guide.contact.friction_coefficient = friction;
    if (vtu_every >= 0) settings.vtu_every = vtu_every;
    if (out_dir.empty()) out_dir = (fs::path("results") / settings.name).string();
    pipeline::print_effective_options("simulate", {{"model", model_path},
                                         {"scenario_file", scenario_path.string()},
                                         {"markers", markers_path},
                                         {"phantom", pose_options.phantom},
                                         {"out_dir", out_dir},
                                         {"seed", seed},
                                         {"settings", to_json(settings)}});

    // 2. Model and markers.
    pipeline::print_step("simulate", 2, "Read the model and the markers");
    const ScenarioModel model = read_scenario_model(model_path);
    std::cout << fmt::format("model: {} nodes, {} tetrahedra, {} fixed nodes, {} penalty springs\n",
                             model.mesh.nodes.size(), model.mesh.tets.size(), model.fixed_nodes.size(),
                             model.springs.size());
    std::vector<MarkerDefinition> markers;
    if (!markers_path.empty()) markers = read_marker_definitions(markers_path);
    resolve_scenario_pose(model, settings);  // prints the pose; summary.json records it
    const double load_s = wall.seconds();

    // 3. Simulate.
    pipeline::print_step("simulate", 3, fmt::format("Run {} ({} mode)", settings.name, to_string(settings.mode)));
    SimulationOptions options;
    options.out_dir = out_dir;
    options.provenance = {{"model", model_path}, {"scenario_file", scenario_path.string()},
                          {"markers", markers_path}, {"phantom", pose_options.phantom}, {"seed", seed}};
    const int expected = settings.step_count(make_guide_trajectory(settings).end_time_s());
    pipeline::Progress progress("simulate", "steps", expected);
    options.on_step = [&](const StepRecord& r) { progress.update(r.step); };
    SimulationResult result = run_simulation(model, settings, markers, options);
    progress.finish();

    // 4. A corrected model's prediction-level effects (force relaxation) on the written files.
    apply_model_prediction_effects(model_path, fs::path(out_dir) / "force.csv", result.summary);

    // 5. Report (summary.json is written by the run; add the Slicer files and the wall time).
    pipeline::print_step("simulate", 5, "Slicer files and summary");
    result.summary["outputs_slicer"] = write_run_slicer_files(out_dir, result, settings, pose_options.scene());
    result.summary["timings"]["load_s"] = load_s;
    result.summary["timings"]["wall_s"] = wall.seconds();
    result.summary["timings"]["peak_memory_mib"] = pipeline::peak_memory_mib();
    pipeline::write_json_atomic(fs::path(out_dir) / "summary.json", result.summary);
    print_run_summary(result.summary, result.run.steps);
    std::cout << "wrote " << (fs::path(out_dir) / "summary.json").string() << "\n";
  });
}
