#pragma once
// The diagnosis report of prostasim-diagnose: diagnosis.json (every number) and diagnosis.txt
// (the story a person reads: what disagreed, which effect was named and why, the value with its
// uncertainty, the runners-up, what the data cannot tell apart or detect, and the gap before and
// after the correction).
#include <ostream>
#include <string>

#include <nlohmann/json.hpp>

#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/diagnosis/effect_model_file.hpp"
#include "prostasim/diagnosis/experiment_case.hpp"
#include "prostasim/diagnosis/indentation_residuals.hpp"

namespace prostasim::diagnosis {

struct DiagnosisReportInputs {
  const IndentationMeasurements& measured;
  const IndentationCase& experiment;
  const DiagnosisResult& result;
  const IndentationResidualAnalysis& before;
  const IndentationResidualAnalysis& after;
  const IndentationPrediction& predicted_before;
  const IndentationPrediction& predicted_after;
  const CorrectedModelFiles& files;
};

// Candidates whose typical magnitude would not be noticed in these data (detection probability
// below one half in the last screening round), with that probability.
std::vector<std::pair<std::string, double>> undetectable_candidates(const DiagnosisResult& result);

// The fit of `effect` in a round (nullptr when it was not fitted).
const FitResult* find_fit(const DiagnosisRound& round, const std::string& effect);
// "name = value +- se, ..." of one effect's parameters.
std::string format_values(const EffectSpec& spec, const std::vector<double>& values,
                          const std::vector<double>& standard_errors);
// The values of a fit's new effects (one, or two fitted together), "name: ..." for each of two.
std::string format_fit_values(const std::vector<EffectSpec>& specs, const FitResult& fit);
// " (force 1.012, markers 0.998)": held-out RMS per channel in sigma; empty for one channel.
std::string format_channels(const std::map<std::string, double>& channel_rms);

// Part 2 of both stories ("Naming the effect"): per round the residual chi-square, the screening,
// the fits, the decision and the winner with what cannot be told apart from it, then the
// candidates too weak to detect. headers: the indentation's sub-headings ("screening ...",
// "fits ..."); runners_up: list the other fitted candidates after the winner.
struct NamingRoundsStyle {
  bool headers = true;
  bool runners_up = true;
};
void append_naming_rounds(std::ostream& story, const DiagnosisResult& result, const std::vector<EffectSpec>& specs,
                          NamingRoundsStyle style);

nlohmann::json diagnosis_report_json(const DiagnosisReportInputs& inputs);
std::string diagnosis_story(const DiagnosisReportInputs& inputs);

}  // namespace prostasim::diagnosis
