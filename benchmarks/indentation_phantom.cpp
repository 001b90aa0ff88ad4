// The indentation protocol on a model (the ~35k-tet phantom): 1,000 steps of 0.01 s, end to end,
// in the dynamic and the condensed modes, plus the cost of one back-solve and one implicit Euler
// free-motion step on the same system. Prints wall and CPU seconds (CPU = this process, all
// threads: on a loaded machine wall time measures the neighbours).
//   build/bench/indentation_phantom --model case/model/model.json --markers case/phantom/markers.csv
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/pipeline/stage.hpp"
#include "prostasim/scenario/scenario_model.hpp"
#include "prostasim/scenario/scenario_simulation.hpp"
#include "prostasim/pipeline/timing.hpp"

using namespace prostasim;
using namespace prostasim::fem;
using namespace prostasim::contact;
using namespace prostasim::scenario;

int main(int argc, char** argv) {
  CLI::App app{"Indentation protocol benchmark"};
  std::string model_path, markers_path, scenario_path = pipeline::data_dir() + "/scenarios/indentation.json";
  std::vector<std::string> modes = {"dynamic", "condensed"};
  int repeats = 1;
  app.add_option("--model", model_path, "model.json")->required();
  app.add_option("--markers", markers_path, "markers.csv");
  app.add_option("--scenario-file", scenario_path, "scenario file");
  app.add_option("--modes", modes, "modes to run");
  app.add_option("--repeats", repeats, "runs per mode (best reported)");
  CLI11_PARSE(app, argc, argv);

  pipeline::Stopwatch load_wall;
  const double load_cpu0 = pipeline::process_cpu_seconds();
  const ScenarioModel model = read_scenario_model(model_path);
  std::vector<MarkerDefinition> markers;
  if (!markers_path.empty()) markers = read_marker_definitions(markers_path);
  const double load_wall_s = load_wall.seconds(), load_cpu_s = pipeline::process_cpu_seconds() - load_cpu0;
  fmt::print("model: {} nodes, {} tets, {} fixed; load {:.3f} s wall, {:.3f} s CPU\n", model.mesh.nodes.size(),
             model.mesh.tets.size(), model.fixed_nodes.size(), load_wall_s, load_cpu_s);

  // One back-solve and one free-motion step of the dynamic system.
  {
    auto body = model.make_body();
    DynamicTissue tissue(*body, model.fixed_nodes, {});
    tissue.initialize();
    const int n = 200;
    Eigen::VectorXd b = Eigen::VectorXd::Ones(tissue.integrator().dofs().free_count()), x;
    auto& factor = const_cast<ImplicitEuler&>(tissue.integrator()).factor();
    pipeline::Stopwatch w;
    double c0 = pipeline::process_cpu_seconds();
    for (int k = 0; k < n; ++k) factor.solve(b, x);
    fmt::print("back-solve ({} free DOFs, fill {}): {:.3f} ms wall, {:.3f} ms CPU\n", b.size(),
               factor.info().factor_nonzeros, 1e3 * w.seconds() / n, 1e3 * (pipeline::process_cpu_seconds() - c0) / n);
    w.reset();
    c0 = pipeline::process_cpu_seconds();
    for (int k = 0; k < n; ++k) {
      tissue.predict();
      tissue.commit();
    }
    fmt::print("free-motion step (predict + commit): {:.3f} ms wall, {:.3f} ms CPU\n", 1e3 * w.seconds() / n,
               1e3 * (pipeline::process_cpu_seconds() - c0) / n);
  }

  for (const auto& mode : modes) {
    ScenarioSettings settings = read_scenario_settings(scenario_path);
    settings.mode = simulation_mode_from_string(mode);
    settings.vtu_every = 0;
    double best_wall = 1e30;
    for (int r = 0; r < repeats; ++r) {
      pipeline::Stopwatch wall;
      const double c0 = pipeline::process_cpu_seconds();
      const SimulationResult result = run_simulation(model, settings, markers);
      const double wall_s = wall.seconds(), cpu_s = pipeline::process_cpu_seconds() - c0;
      const auto& t = result.summary["timings"];
      if (wall_s < best_wall) best_wall = wall_s;
      fmt::print(
          "{}: {} steps; run {:.3f} s wall, {:.3f} s CPU (+ load {:.3f} s wall = {:.3f} s end to end); "
          "setup {:.3f} s; stepping {:.3f} s = {:.0f} steps/s; per step {:.4f} ms solve + {:.4f} ms "
          "constraints (Gauss-Seidel {:.4f} ms, response back-solves {:.3f} s total, {} columns); "
          "max GS sweeps {}, unconverged {}; peak {:.0f} MiB\n",
          mode, result.run.steps, wall_s, cpu_s, load_wall_s, wall_s + load_wall_s, t["setup_s"].get<double>(),
          t["stepping_s"].get<double>(), t["steps_per_s"].get<double>(), t["per_step_solve_ms"].get<double>(),
          t["per_step_constraint_ms"].get<double>(), 1e3 * result.run.gauss_seidel_s / result.run.steps,
          t["response_back_solves_s"].get<double>(), t["response_columns"].get<int>(), result.run.max_gs_iterations,
          result.run.unconverged_steps, pipeline::peak_memory_mib());
      std::string line = "  final |d| per marker:";
      for (const auto& m : result.summary["final_markers"])
        line += fmt::format(" {}:{:.4f}", m["marker"].get<int>(), m["magnitude_mm"].get<double>());
      fmt::print("{} mm\n", line);
    }
    fmt::print("{}: best end-to-end {:.3f} s (target 6 s; SOFA 80 s)\n", mode, best_wall + load_wall_s);
  }
  return 0;
}
