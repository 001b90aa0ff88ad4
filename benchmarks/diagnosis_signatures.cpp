// How big is each candidate effect in the indentation data, and what does one forward run cost?
//   build/bench/diagnosis_signatures --model case/model/model.json --phantom case/phantom/phantom.json
//       --markers case/phantom/markers.csv [--hold-s 10] [--time-step-s 0.1]
// Prints, per effect at a few magnitudes: RMS marker signature (mm, per axis), max marker
// signature, RMS force signature (mN), and the run's wall time; plus the forward-step check
// (0.1 s against 0.01 s quasi-static steps).
#include <cmath>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/diagnosis/indentation_forward.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "prostasim/scenario/scenario_simulation.hpp"

using namespace prostasim;
using namespace prostasim::fem;
using namespace prostasim::contact;
using namespace prostasim::scenario;
using namespace prostasim::diagnosis;

namespace {
struct Signature {
  double marker_rms_mm = 0, marker_max_mm = 0, force_rms_mN = 0;
};
Signature signature(const IndentationPrediction& a, const IndentationPrediction& b) {
  Signature s;
  double sum = 0, force = 0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < a.time_s.size(); ++k) {
    for (std::size_t m = 0; m < a.marker_ids.size(); ++m) {
      const Eigen::Vector3d d = a.displacement_mm[k][m] - b.displacement_at(m, a.time_s[k]);
      sum += d.squaredNorm();
      n += 3;
      s.marker_max_mm = std::max(s.marker_max_mm, d.norm());
    }
    force += std::pow(a.force_mN[k] - b.force_at(a.time_s[k]), 2);
  }
  s.marker_rms_mm = std::sqrt(sum / n);
  s.force_rms_mN = std::sqrt(force / a.time_s.size());
  return s;
}
}  // namespace

int main(int argc, char** argv) {
  std::cout << std::unitbuf;
  CLI::App app{"Effect signatures of the indentation forward model"};
  std::string model_path, phantom_path, markers_path;
  double hold_s = 10.0, step = 0.1, distance = 5.0;
  bool skip_nonlinear = false, timings = false;
  double corotational_step = 0.0;
  app.add_option("--corotational-step", corotational_step, "try a corotational dynamic run with this step");
  app.add_flag("--timings", timings);
  app.add_flag("--skip-nonlinear", skip_nonlinear);
  app.add_option("--model", model_path)->required();
  app.add_option("--phantom", phantom_path);
  app.add_option("--markers", markers_path)->required();
  app.add_option("--hold-s", hold_s);
  app.add_option("--time-step-s", step);
  app.add_option("--distance-mm", distance);
  CLI11_PARSE(app, argc, argv);

  const ScenarioModel model = read_scenario_model(model_path);
  ScenarioSettings settings;
  if (!phantom_path.empty()) apply_phantom_geometry(settings, phantom_path);
  settings.hold_s = hold_s;
  settings.guide.distance_mm = distance;
  const auto markers = read_marker_definitions(markers_path);
  IndentationForwardOptions options;
  options.time_step_s = step;
  IndentationForward forward(model, settings, markers, options);
  if (corotational_step > 0) {
    ScenarioModel corot = model;
    corot.formulation = ElementFormulation::corotational;
    ScenarioSettings s = forward.settings();
    s.mode = SimulationMode::dynamic;
    s.time_step_s = corotational_step;
    s.duration_s = std::round(s.duration_s / corotational_step) * corotational_step;
    pipeline::Stopwatch w;
    try {
      const auto r = run_simulation(corot, s, markers);
      std::cout << "corotational dynamic run " << w.seconds() << " s\n" << r.summary["timings"].dump(1) << "\n";
    } catch (const std::exception& e) {
      std::cout << "corotational dynamic run failed after " << w.seconds() << " s: " << e.what() << "\n";
    }
  }
  if (timings) {
    ScenarioSettings s = forward.settings();
    s.mode = SimulationMode::quasi_static;
    const auto r = run_simulation(model, s, markers);
    std::cout << r.summary["timings"].dump(1) << "\n";
    s.mode = SimulationMode::condensed;
    const auto c = run_simulation(model, s, markers);
    std::cout << c.summary["timings"].dump(1) << "\n";
  }
  std::cout << std::flush << fmt::format("model {}: {} nodes, {} tets; {} candidates\n" , model_path, model.mesh.nodes.size(),
                           model.mesh.tets.size(), forward.candidates().size());
  pipeline::Stopwatch watch;
  const IndentationPrediction baseline = forward.predict({});
  std::cout << std::flush << fmt::format("baseline run {:.3f} s; final force {:.1f} mN; largest marker displacement {:.3f} mm\n",
                           watch.seconds(), baseline.force_mN.back(), [&] {
                             double m = 0;
                             for (const auto& d : baseline.displacement_mm.back()) m = std::max(m, d.norm());
                             return m;
                           }());
  for (std::size_t m = 0; m < baseline.marker_ids.size(); ++m)
    std::cout << std::flush << fmt::format("  marker {} final d = ({:.3f}, {:.3f}, {:.3f}) mm\n" , baseline.marker_ids[m],
                             baseline.displacement_mm.back()[m].x(), baseline.displacement_mm.back()[m].y(),
                             baseline.displacement_mm.back()[m].z());
  {
    IndentationForwardOptions fine = options;
    fine.time_step_s = 0.01;
    IndentationForward reference(model, settings, markers, fine);
    pipeline::Stopwatch w;
    const auto r = reference.predict({});
    const Signature s = signature(baseline, r);
    std::cout << std::flush << fmt::format("forward step {} s against 0.01 s: marker RMS {:.2e} mm (max {:.2e}), force RMS {:.2e} mN "
                             "(0.01 s run {:.2f} s)\n",
                             step, s.marker_rms_mm, s.marker_max_mm, s.force_rms_mN, w.seconds());
  }
  std::cout << std::flush << fmt::format("{:<36} {:>10} {:>12} {:>12} {:>12} {:>8}\n" , "effect", "value", "marker_rms_mm",
                           "marker_max_mm", "force_rms_mN", "run_s");
  for (const auto& spec : forward.candidates()) {
    const auto& p = spec.parameters.back();
    std::vector<double> magnitudes;
    if (spec.name == effect_names::boundary_penalty) magnitudes = {0.05, 0.2, 1.0};
    else if (spec.name == effect_names::hyperelastic_material) magnitudes = {1.0};
    else if (spec.name == effect_names::viscoelastic_relaxation) magnitudes = {0.1, 0.3};
    else if (spec.name == effect_names::interface_sliding) magnitudes = {0.5, 0.2, 0.05};
    else magnitudes = {0.7, 1.5};
    for (double v : magnitudes) {
      if (skip_nonlinear && spec.name == effect_names::hyperelastic_material) continue;
      EffectValues values;
      values[spec.name] = spec.parameters.size() == 2 ? std::vector<double>{spec.parameters[0].null_value, v}
                                                      : std::vector<double>{v};
      pipeline::Stopwatch w;
      const auto pred = forward.predict(values);
      const Signature s = signature(pred, baseline);
      std::cout << std::flush << fmt::format("{:<36} {:>10.3g} {:>12.4f} {:>12.4f} {:>12.2f} {:>8.3f}\n" , spec.name, v,
                               s.marker_rms_mm, s.marker_max_mm, s.force_rms_mN, w.seconds());
    }
    (void)p;
  }
  std::cout << std::flush << fmt::format("elastic runs {}, {:.2f} s; unconverged Gauss-Seidel steps {}\n" , forward.elastic_runs(),
                           forward.elastic_seconds(), forward.unconverged_steps());
  return 0;
}
