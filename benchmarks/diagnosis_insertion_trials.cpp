// Random hidden-effect trials of the insertion diagnosis (ultrasound tip, optionally the markers
// during the insertion): identification rate, false positives on negative controls, confusion,
// fitted-magnitude errors, final tip RMSE over noise and wall time per diagnosis.
//   build/bench/diagnosis_insertion_trials --model case/model/model.json --phantom case/phantom/phantom.json
//       --markers case/phantom/markers.csv --trials 20 --nulls 5 --seed 1 [--effects bevel_curvature,shaft_friction]
//       [--no-markers] [--no-force] [--bevel-floor 0.001] [--json out.json]
// Magnitudes are drawn uniformly from each effect's trial range (a detectable part of its
// documented range); each diagnosis uses a fresh forward model (no cached run of the truth).
#include <cmath>
#include <iostream>
#include <map>
#include <random>
#include <sstream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/diagnosis/experiment_case.hpp"
#include "prostasim/diagnosis/insertion_measurements.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/stage.hpp"

#include "experiment_case_options.hpp"

using namespace prostasim;
using namespace prostasim::contact;
using namespace prostasim::diagnosis;

namespace {
struct TrialRange {
  std::string effect;
  double lower, upper;     // drawn uniformly
  double exclude_below;    // |value| below this is redrawn (too small to be an effect)
};
}  // namespace

int main(int argc, char** argv) {
  std::cout << std::unitbuf;
  CLI::App app{"Hidden-effect trials of prostasim's insertion diagnosis"};
  ExperimentCaseOptions c;
  int trials = 20, nulls = 5;
  unsigned seed = 1;
  std::string json_path, effects = "bevel_curvature,shaft_friction";
  bool no_markers = false, no_force = false;
  // |delta kappa| below ~0.0015 /mm is below detection on the coarse phantom (tip SNR 0.35).
  double bevel_floor = 0.001;
  stages::add_experiment_case_options(app, c);
  app.add_option("--trials", trials, "hidden-effect trials");
  app.add_option("--nulls", nulls, "negative controls (noise only)");
  app.add_option("--seed", seed, "seed of the draws");
  app.add_option("--effects", effects, "hidden effects drawn in turn (comma separated)");
  app.add_flag("--no-markers", no_markers, "no markers during the insertion");
  app.add_flag("--no-force", no_force, "no axial force of the insertion device");
  app.add_option("--json", json_path, "write every trial here");
  app.add_option("--bevel-floor", bevel_floor, "smallest |delta_kappa_per_mm| drawn (1/mm)");
  CLI11_PARSE(app, argc, argv);

  auto ins = load_insertion_case(c);
  const std::vector<TrialRange> ranges = {
      {effect_names::bevel_curvature, -0.004, 0.008, bevel_floor},
      {effect_names::shaft_friction, 1.0, 8.0, 0.0},
      {effect_names::boundary_penalty, 0.5, 3.0, 0.0},
      {"organ_stiffness_bias:prostate", 0.5, 2.0, 0.0},
  };
  std::vector<TrialRange> usable;
  std::stringstream list(effects);
  for (std::string name; std::getline(list, name, ',');)
    for (const auto& r : ranges)
      if (r.effect == name) usable.push_back(r);
  PROSTASIM_CHECK(!usable.empty() || trials == 0, pipeline::UsageError, "--effects: none of the known trial effects");
  const std::vector<MarkerDefinition> markers = no_markers ? std::vector<MarkerDefinition>{} : ins->markers;

  std::mt19937 random(seed);
  nlohmann::json all = nlohmann::json::array();
  std::map<std::string, std::map<std::string, int>> confusion;  // truth -> named first -> count
  int correct = 0, hidden_trials = 0, false_positives = 0, within_20 = 0, rmse_ok = 0;
  double total_s = 0.0, total_cpu_s = 0.0;
  std::cout << fmt::format("{:>3} {:<30} {:>10} {:<30} {:>10} {:>7} {:>8} {:>7} {:>7} {:>6} {:>6}\n", "#", "hidden",
                           "value", "named first", "fitted", "err_%", "rmse/nz", "snr_tip", "snr_mk", "s", "cpu_s");
  for (int k = 0; k < trials + nulls; ++k) {
    EffectValues hidden;
    const bool null = k >= trials;
    std::string truth_name = "none";
    double value = 0.0;
    if (!null) {
      const TrialRange& r = usable[static_cast<std::size_t>(k) % usable.size()];
      do value = std::uniform_real_distribution<double>(r.lower, r.upper)(random);
      while (std::abs(value) < r.exclude_below);
      hidden[r.effect] = {value};
      truth_name = r.effect;
      ++hidden_trials;
    }
    const unsigned noise_seed = 2000u + static_cast<unsigned>(k);
    const InsertionPrediction truth = ins->forward->predict(hidden);
    const InsertionMeasurements measured =
        synthesize_insertion_measurements(truth, markers, ins->noise, noise_seed, true, !markers.empty(), !no_force);
    const InsertionSignal signal = insertion_signal(truth, ins->forward->predict({}), measured, ins->noise);
    pipeline::Stopwatch watch;
    const double cpu_start = static_cast<double>(std::clock()) / CLOCKS_PER_SEC;
    auto fresh = load_insertion_case(c, markers);
    const Observations o = make_insertion_observations(measured, fresh->noise);
    const ForwardModel model = [&](const EffectValues& v) {
      return predicted_insertion_observations(fresh->forward->predict(v), measured);
    };
    DiagnosisOptions options;
    options.held_out = HeldOutScheme::fit_prefix_predict_rest;
    const DiagnosisResult result = diagnose(model, o, fresh->forward->candidates(), options);
    const InsertionErrors after = insertion_errors(measured, fresh->forward->predict(result.final_values), fresh->noise);
    const double seconds = watch.seconds();
    const double cpu_s = static_cast<double>(std::clock()) / CLOCKS_PER_SEC - cpu_start;
    total_s += seconds;
    total_cpu_s += cpu_s;
    const std::string named = result.added_effects.empty() ? "none" : result.added_effects.front();
    ++confusion[truth_name][named];
    double error = 0.0, fitted = std::nan("");
    if (!null) {
      if (named == truth_name) ++correct;
      if (result.final_values.count(truth_name)) {
        fitted = result.final_values.at(truth_name).at(0);
        const EffectSpec& spec = find_effect(fresh->forward->candidates(), truth_name);
        error = std::abs(fitted - value) / std::abs(value - spec.parameters[0].null_value);
        if (error <= 0.2) ++within_20;
      } else {
        error = 1.0;
      }
    } else if (!result.added_effects.empty()) {
      ++false_positives;
    }
    const double ratio = after.tip_rmse_mm / after.tip_noise_rmse_mm;
    if (ratio <= 1.2) ++rmse_ok;
    std::cout << fmt::format("{:>3} {:<30} {:>10.4g} {:<30} {:>10.4g} {:>7.1f} {:>8.2f} {:>7.2f} {:>7.2f} {:>6.1f} {:>6.1f}\n",
                             k + 1, truth_name, value, named, fitted, 100.0 * error, ratio, signal.tip_snr,
                             signal.marker_snr, seconds, cpu_s);
    all.push_back({{"hidden", truth_name}, {"value", value}, {"named", result.added_effects},
                   {"final_values", to_json(result)["final_values"]}, {"magnitude_error", error},
                   {"tip_rmse_over_noise", ratio}, {"signal", to_json(signal)}, {"seconds", seconds},
                   {"cpu_seconds", cpu_s}, {"runs", fresh->forward->runs()},
                   {"condensations", fresh->forward->condensations()}});
  }
  std::cout << fmt::format(
      "\nidentification: {}/{} = {:.0f}% named first correctly; magnitude within 20%: {}/{}; false positives on "
      "negative controls: {}/{} = {:.0f}%; final tip RMSE <= 1.2 x noise: {}/{}; per diagnosis {:.1f} s wall, "
      "{:.1f} s CPU (mean); peak memory {:.0f} MiB\n",
      correct, hidden_trials, 100.0 * correct / std::max(1, hidden_trials), within_20, hidden_trials, false_positives,
      nulls, 100.0 * false_positives / std::max(1, nulls), rmse_ok, trials + nulls,
      total_s / std::max(1, trials + nulls), total_cpu_s / std::max(1, trials + nulls), pipeline::peak_memory_mib());
  std::cout << "confusion (hidden -> named first):\n";
  for (const auto& [truth, row] : confusion)
    for (const auto& [named, count] : row) std::cout << fmt::format("  {:<34} -> {:<34} {}\n", truth, named, count);
  if (!json_path.empty()) pipeline::write_json_atomic(json_path, {{"trials", all}});
  return 0;
}
