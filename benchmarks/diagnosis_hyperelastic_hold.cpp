// The hyperelastic_material candidate's forward run against the linear one it is compared with,
// on a twin/diagnose case: for each variant (organ factors as hidden effects), the linear
// quasi-static run and the neo-Hookean implicit-Euler run of the same push and hold, exactly as
// IndentationForward runs them. Prints whether each completes, the most compressed element at
// the end, the final and peak guide force, wall and CPU time, and where the neo-Hookean time goes.
//   build/bench/diagnosis_hyperelastic_hold --model case/model/model.json --phantom case/phantom/phantom.json
//       --markers case/phantom/markers.csv --travel-mm 10 [--variant "name=effects" ...]
// Default variants: the model, adipose x 0.3, bladder/rectal wall/prostate x 3, every organ x 0.3
// and every organ x 3. Every committed neo-Hookean state is free of inverted elements (the
// element force refuses det F <= 0 and Newton halves such steps), so "completes" means no inversion.
#include <cmath>
#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/diagnosis/experiment_case.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/timing.hpp"
#include "prostasim/scenario/scenario_simulation.hpp"

#include "experiment_case_options.hpp"

using namespace prostasim;
using namespace prostasim::diagnosis;

namespace {

struct Outcome {
  bool ok = false;
  scenario::SimulationResult result;
  std::string message;
  double wall_s = 0.0, cpu_s = 0.0, final_force_mN = 0.0, peak_force_mN = 0.0;
  scenario::TissueTimings timings;
  fem::ElementDeformation worst;
  int steps = 0;
};

Outcome run(const scenario::ScenarioModel& model, scenario::ScenarioSettings s, const IndentationCase& c,
            double time_step_s) {
  Outcome o;
  s.time_step_s = time_step_s;
  s.mode = all_tissue_linear(model) ? scenario::SimulationMode::quasi_static : scenario::SimulationMode::dynamic;
  pipeline::Stopwatch watch;
  const double cpu = pipeline::process_cpu_seconds();
  try {
    o.result = scenario::run_simulation(model, s, c.markers);
    const scenario::SimulationResult& r = o.result;
    o.ok = true;
    o.steps = static_cast<int>(r.steps.size());
    o.timings = r.tissue_timings;
    for (const auto& step : r.steps)
      for (const auto& [name, value] : step.actor_values.at(0))
        if (name == "contact_force_along_travel_mN") {
          o.final_force_mN = value;
          o.peak_force_mN = std::max(o.peak_force_mN, value);
        }
    o.worst = model.make_body()->most_compressed_element(r.final_displacement_mm);
  } catch (const std::exception& e) {
    o.message = e.what();
  }
  o.wall_s = watch.seconds();
  o.cpu_s = pipeline::process_cpu_seconds() - cpu;
  return o;
}

double along_travel_mN(const scenario::StepRecord& step) {
  for (const auto& [name, value] : step.actor_values.at(0))
    if (name == "contact_force_along_travel_mN") return value;
  return 0.0;
}

// The coarse-step run against the fine-step one at the coarse run's samples (the fine sample at
// the same time).
void print_step_accuracy(const scenario::SimulationResult& coarse, const scenario::SimulationResult& fine,
                         const std::string& csv_path) {
  std::string csv = "time_s,force_coarse_step_mN,force_fine_step_mN,force_difference_mN,marker_difference_rms_mm\n";
  const double fine_step = fine.time_s.at(1) - fine.time_s.at(0);
  double sum = 0.0, worst = 0.0, force_sum = 0.0, force_worst = 0.0;
  std::size_t n = 0, forces = 0;
  for (std::size_t k = 1; k < coarse.time_s.size(); ++k) {
    const auto j = static_cast<std::size_t>(std::lround(coarse.time_s[k] / fine_step));
    if (j >= fine.time_s.size() || std::abs(fine.time_s[j] - coarse.time_s[k]) > 1e-6) continue;
    double sample_sum = 0.0;
    for (std::size_t m = 0; m < coarse.marker_displacement_mm[k].size(); ++m) {
      const double d = (coarse.marker_displacement_mm[k][m] - fine.marker_displacement_mm[j][m]).norm();
      sum += d * d, worst = std::max(worst, d), ++n, sample_sum += d * d;
    }
    const double f = along_travel_mN(coarse.steps[k - 1]) - along_travel_mN(fine.steps[j - 1]);
    force_sum += f * f, force_worst = std::max(force_worst, std::abs(f)), ++forces;
    csv += fmt::format("{:.6g},{:.6f},{:.6f},{:.6f},{:.6e}\n", coarse.time_s[k], along_travel_mN(coarse.steps[k - 1]),
                       along_travel_mN(fine.steps[j - 1]), f,
                       std::sqrt(sample_sum / std::max<std::size_t>(1, coarse.marker_displacement_mm[k].size())));
  }
  if (!csv_path.empty()) pipeline::write_text_atomic(csv_path, csv);
  const double ratio = (coarse.time_s.at(1) - coarse.time_s.at(0)) / fine_step;
  std::cout << fmt::format("  neo-Hookean at {:.3g} x the step against the linear run's step, at {} common samples: "
                           "markers {:.2e} mm RMS ({:.2e} max), force {:.2f} mN RMS ({:.2f} max)\n",
                           ratio, forces, std::sqrt(sum / std::max<std::size_t>(1, n)), worst,
                           std::sqrt(force_sum / std::max<std::size_t>(1, forces)), force_worst);
}

}  // namespace

int main(int argc, char** argv) {
  std::cout << std::unitbuf;
  CLI::App app{"Neo-Hookean against linear forward runs of the indentation diagnosis"};
  ExperimentCaseOptions c;
  std::vector<std::string> variants;
  bool accuracy = false;
  stages::add_experiment_case_options(app, c);
  app.add_flag("--accuracy", accuracy, "also run the neo-Hookean model at the linear step and compare");
  app.add_option("--variant", variants, "name=effects (prostasim-twin --effects syntax), repeatable");
  scenario::ConstraintRoundOptions rounds;
  std::string acceleration = scenario::to_string(rounds.acceleration);
  app.add_option("--max-rounds", rounds.max_rounds, "constraint rounds a neo-Hookean step (at most)");
  app.add_option("--round-acceleration", acceleration, "aitken or none: how a further round's forces are chosen");
  app.add_option("--round-tolerance", rounds.tolerance_mm, "a step's rounds end when one moves the contact nodes by at most this (mm)");
  std::string accuracy_csv;
  app.add_option("--accuracy-csv", accuracy_csv, "write --accuracy's per-sample differences to this CSV");
  bool converged_reference = false;
  app.add_flag("--converged-reference", converged_reference,
               "--accuracy's reference at the linear step runs its rounds to 1e-4 mm (at most 30, Aitken) instead of "
               "the rounds of --max-rounds");
  CLI11_PARSE(app, argc, argv);
  const double neo_hookean_step = c.neo_hookean_time_step_s;  // --neo-hookean-step, the case options'
  if (!scenario::round_acceleration_from_string(acceleration, rounds.acceleration)) {
    std::cerr << "--round-acceleration \"" << acceleration << "\": give aitken or none\n";
    return 3;
  }
  if (variants.empty())
    variants = {"model=", "adipose_x0.3=organ_stiffness_bias:adipose=0.3",
                "stiff_x3=organ_stiffness_bias:bladder=3;organ_stiffness_bias:rectal_wall=3;organ_stiffness_bias:prostate=3",
                "all_x0.3=", "all_x3="};

  const auto ic = load_indentation_case(c, 0.0);
  const auto& specs = ic->forward->candidates();
  auto every_organ = [&](double factor) {
    std::string text;
    for (const auto& s : specs)
      if (s.name.rfind(effect_names::organ_stiffness_bias_prefix, 0) == 0) text += fmt::format("{}={};", s.name, factor);
    return text;
  };
  std::cout << fmt::format("model: {} nodes, {} tetrahedra; travel {} mm, {:.1f} s simulated at {} s steps "
                           "(linear), {} s (neo-Hookean)\n",
                           ic->model.mesh.nodes.size(), ic->model.mesh.tets.size(), ic->settings.guide.distance_mm,
                           ic->forward->settings().duration_s, ic->forward->settings().time_step_s, neo_hookean_step);
  for (const std::string& variant : variants) {
    const auto equals = variant.find('=');
    const std::string name = variant.substr(0, equals);
    std::string effects = equals == std::string::npos ? "" : variant.substr(equals + 1);
    if (name == "all_x0.3" && effects.empty()) effects = every_organ(0.3);
    if (name == "all_x3" && effects.empty()) effects = every_organ(3.0);
    const EffectValues values = parse_effect_values(effects, specs);
    const scenario::ScenarioModel linear = apply_structural_effects(ic->model, values, specs);
    scenario::ScenarioSettings settings = ic->forward->settings();
    settings.constraint_rounds = rounds;
    const Outcome lin = run(linear, settings, *ic, settings.time_step_s);
    const Outcome nh = run(with_neo_hookean_tissue(linear), settings, *ic, neo_hookean_step);
    std::cout << fmt::format("\n{} ({})\n", name, effects.empty() ? "as modelled" : effects);
    for (const auto* o : {&lin, &nh}) {
      const char* law = o == &lin ? "linear" : "neo-Hookean";
      if (!o->ok) {
        std::cout << fmt::format("  {:<12} FAILED after {:.1f} s wall: {}\n", law, o->wall_s, o->message);
        continue;
      }
      std::cout << fmt::format("  {:<12} completes {} steps; final force {:.1f} mN (peak {:.1f}); most compressed: "
                               "det F {:.3f}, {} inverted; {:.2f} s wall, {:.2f} s CPU\n",
                               law, o->steps, o->final_force_mN, o->peak_force_mN, o->worst.det_F,
                               o->worst.inverted_count, o->wall_s, o->cpu_s);
    }
    if (lin.ok && nh.ok) {
      const auto& t = nh.timings;
      std::cout << fmt::format("  neo-Hookean / linear: {:.1f} x wall, {:.1f} x CPU; force {:+.2f} %\n",
                               nh.wall_s / lin.wall_s, nh.cpu_s / lin.cpu_s,
                               100.0 * (nh.final_force_mN - lin.final_force_mN) / lin.final_force_mN);
      std::cout << fmt::format("  neo-Hookean time: initialise {:.2f} s, Newton (predict + equilibrium) {:.2f} s, "
                               "responses {:.2f} s ({} columns, most of them inside the initialisation), "
                               "compliance {:.2f} s, correct {:.2f} s, the rest (contact, markers) {:.2f} s; {} Newton "
                               "iterations ({:.2f} per step, at most {}), worst residual {:.1e}\n",
                               t.initialize_s, t.predict_s, t.response_s, t.response_columns, t.compliance_s,
                               t.correct_s, nh.wall_s - t.initialize_s - t.predict_s - t.compliance_s - t.correct_s,
                               t.newton_iterations, double(t.newton_iterations) / nh.steps,
                               t.max_step_newton_iterations, t.worst_newton_residual);
      const auto& run = nh.result.run;
      std::cout << fmt::format("  neo-Hookean constraint rounds ({}, at most {} a step): {} in {} steps, {} steps ended "
                               "at the cap, worst last change {:.4f} mm\n",
                               scenario::to_string(settings.constraint_rounds.acceleration),
                               settings.constraint_rounds.max_rounds, run.constraint_rounds, run.steps,
                               run.round_limited_steps, run.worst_round_change_mm);
    }
    if (accuracy && nh.ok) {
      scenario::ScenarioSettings reference = settings;
      if (converged_reference) reference.constraint_rounds = {30, 1e-4, scenario::RoundAcceleration::aitken};
      const Outcome fine = run(with_neo_hookean_tissue(linear), reference, *ic, settings.time_step_s);
      std::string csv_path;  // one file per variant: NAME_ before the file name
      if (!accuracy_csv.empty()) {
        std::filesystem::path p(accuracy_csv);
        csv_path = p.replace_filename(name + "_" + p.filename().string()).string();
      }
      if (fine.ok) print_step_accuracy(nh.result, fine.result, csv_path);
      else std::cout << "  neo-Hookean at the linear step FAILED: " << fine.message << "\n";
    }
  }
  return 0;
}
