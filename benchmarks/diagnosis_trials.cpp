// Random hidden-effect trials of the discrepancy workflow: identification rate, false positives on
// negative controls, confusion between effects, fitted-magnitude errors, final RMSE over noise and
// wall time per diagnosis.
//   build/bench/diagnosis_trials --model case/model/model.json --phantom case/phantom/phantom.json
//       --markers case/phantom/markers.csv --trials 24 --nulls 6 --seed 1 [--json out.json]
// Magnitudes are drawn from each effect's trial range (a detectable part of its documented range).
#include <cmath>
#include <iostream>
#include <map>
#include <random>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/diagnosis/experiment_case.hpp"
#include "prostasim/diagnosis/indentation_residuals.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/stage.hpp"

#include "experiment_case_options.hpp"

using namespace prostasim;
using namespace prostasim::diagnosis;

namespace {
struct TrialRange {
  std::string effect;
  std::vector<std::pair<double, double>> ranges;  // per parameter
};
}  // namespace

int main(int argc, char** argv) {
  std::cout << std::unitbuf;
  CLI::App app{"Hidden-effect trials of prostasim's diagnosis"};
  ExperimentCaseOptions c;
  int trials = 24, nulls = 6;
  unsigned seed = 1;
  std::string json_path;
  bool with_nonlinear = false;
  stages::add_experiment_case_options(app, c);
  app.add_option("--trials", trials, "hidden-effect trials");
  app.add_option("--nulls", nulls, "negative controls (noise only)");
  app.add_option("--seed", seed, "seed of the draws");
  app.add_option("--json", json_path, "write every trial here");
  app.add_flag("--with-nonlinear", with_nonlinear, "include hyperelastic_material trials");
  CLI11_PARSE(app, argc, argv);

  auto twin = load_indentation_case(c, 0.0);
  const std::vector<TrialRange> ranges = {
      {"boundary_penalty", {{0.1, 2.0}}},
      {"organ_stiffness_bias:prostate", {{0.5, 2.0}}},
      {"organ_stiffness_bias:adipose", {{0.6, 1.8}}},
      {"organ_stiffness_bias:rectal_wall", {{0.5, 2.0}}},
      {"organ_stiffness_bias:bladder", {{0.5, 2.0}}},
      {"viscoelastic_relaxation", {{1.0, 10.0}, {0.1, 0.5}}},
      {"interface_sliding", {{0.05, 0.6}}},
  };
  std::vector<TrialRange> usable;
  for (const auto& r : ranges)
    for (const auto& s : twin->forward->candidates())
      if (s.name == r.effect) usable.push_back(r);
  if (with_nonlinear) usable.push_back({"hyperelastic_material", {{1.0, 1.0}}});

  std::mt19937 random(seed);
  nlohmann::json all = nlohmann::json::array();
  std::map<std::string, std::map<std::string, int>> confusion;  // truth -> named first -> count
  int correct = 0, hidden_trials = 0, false_positives = 0, within_20 = 0, rmse_ok = 0;
  double total_s = 0.0;
  std::cout << fmt::format("{:>3} {:<34} {:>18} {:<34} {:>18} {:>7} {:>8} {:>7} {:>6}\n", "#", "hidden", "value",
                           "named first", "fitted", "err_%", "rmse/nz", "snr_m", "s");
  for (int k = 0; k < trials + nulls; ++k) {
    EffectValues hidden;
    const bool null = k >= trials;
    std::string truth_name = "none";
    if (!null) {
      const TrialRange& r = usable[static_cast<std::size_t>(k) % usable.size()];
      std::vector<double> v;
      for (const auto& [lo, hi] : r.ranges) {
        // Stiffness factors: log-uniform, so softer and stiffer are equally likely.
        if (r.effect.rfind("organ", 0) == 0) v.push_back(std::exp(std::uniform_real_distribution<double>(std::log(lo), std::log(hi))(random)));
        else v.push_back(std::uniform_real_distribution<double>(lo, hi)(random));
      }
      if (r.effect.rfind("organ", 0) == 0 && std::abs(v[0] - 1.0) < 0.15) v[0] = v[0] < 1.0 ? 0.85 : 1.15;
      hidden[r.effect] = v;
      truth_name = r.effect;
      ++hidden_trials;
    }
    const unsigned noise_seed = 1000u + static_cast<unsigned>(k);
    const auto truth = twin->forward->predict(hidden);
    const auto measured = synthesize_indentation_measurements(truth, twin->markers, twin->noise, noise_seed);
    const IndentationSignal signal = indentation_signal(truth, twin->forward->predict({}), measured, twin->noise);
    pipeline::Stopwatch watch;
    // A fresh forward per diagnosis, so no cached run of the truth helps it.
    auto fresh = load_indentation_case(c, measured.last_time_s());
    const Observations o = make_indentation_observations(measured, fresh->noise);
    const ForwardModel model = [&](const EffectValues& v) { return predicted_indentation_observations(fresh->forward->predict(v), measured); };
    const DiagnosisResult result = diagnose(model, o, fresh->forward->candidates());
    const auto after = fresh->forward->predict(result.final_values);
    const IndentationResidualAnalysis residual = analyse_indentation_residuals(measured, after, fresh->noise, make_residual_context(*fresh->forward));
    const double seconds = watch.seconds();
    total_s += seconds;
    const std::string named = result.added_effects.empty() ? "none" : result.added_effects.front();
    ++confusion[truth_name][named];
    double error = 0.0;
    std::string fitted_text = "-", truth_text = "-";
    if (!null) {
      if (named == truth_name) ++correct;
      const auto& v = hidden.at(truth_name);
      truth_text.clear();
      for (double x : v) truth_text += fmt::format("{}{:.3g}", truth_text.empty() ? "" : ",", x);
      if (result.final_values.count(truth_name)) {
        const auto& f = result.final_values.at(truth_name);
        const EffectSpec& spec = find_effect(fresh->forward->candidates(), truth_name);
        fitted_text.clear();
        for (std::size_t i = 0; i < f.size(); ++i) {
          fitted_text += fmt::format("{}{:.3g}", fitted_text.empty() ? "" : ",", f[i]);
          const double scale = truth_name.rfind("organ", 0) == 0 || truth_name == "interface_sliding"
                                   ? std::abs(v[i] - spec.parameters[i].null_value)
                                   : std::abs(v[i]);
          error = std::max(error, std::abs(f[i] - v[i]) / scale);
        }
        if (error <= 0.2) ++within_20;
      } else {
        error = 1.0;
      }
    } else if (!result.added_effects.empty()) {
      ++false_positives;
    }
    const double ratio = residual.marker_rms_mm / fresh->noise.marker_sigma_mm;
    if (ratio <= 1.2) ++rmse_ok;
    std::cout << fmt::format("{:>3} {:<34} {:>18} {:<34} {:>18} {:>7.1f} {:>8.2f} {:>7.2f} {:>6.1f}\n", k + 1, truth_name,
                             truth_text, named, fitted_text, 100.0 * error, ratio, signal.marker_snr, seconds);
    all.push_back({{"hidden", truth_name}, {"values", null ? nlohmann::json() : nlohmann::json(hidden.at(truth_name))},
                   {"named", result.added_effects}, {"final_values", to_json(result)["final_values"]},
                   {"magnitude_error", error}, {"rmse_over_noise", ratio}, {"signal", to_json(signal)},
                   {"seconds", seconds}, {"elastic_runs", fresh->forward->elastic_runs()}});
  }
  std::cout << fmt::format(
      "\nidentification: {}/{} = {:.0f}% named first correctly; magnitude within 20%: {}/{}; false positives on "
      "negative controls: {}/{} = {:.0f}%; final RMSE <= 1.2 x noise: {}/{}; wall time per diagnosis {:.1f} s "
      "(mean); peak memory {:.0f} MiB\n",
      correct, hidden_trials, 100.0 * correct / std::max(1, hidden_trials), within_20, hidden_trials, false_positives,
      nulls, 100.0 * false_positives / std::max(1, nulls), rmse_ok, trials + nulls, total_s / (trials + nulls),
      pipeline::peak_memory_mib());
  std::cout << "confusion (hidden -> named first):\n";
  for (const auto& [truth, row] : confusion)
    for (const auto& [named, count] : row) std::cout << fmt::format("  {:<34} -> {:<34} {}\n", truth, named, count);
  if (!json_path.empty()) pipeline::write_json_atomic(json_path, {{"trials", all}});
  return 0;
}
