#pragma once
// The report of the insertion diagnosis (prostasim-diagnose --measured-tip): the story a person
// reads (the effect named, its value and uncertainty, runners-up, what cannot be told apart, and
// the tip RMSE per depth before and after the correction) and its JSON. The residuals it tells
// of are in insertion_residuals.hpp.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/diagnosis/insertion_measurements.hpp"
#include "prostasim/diagnosis/insertion_residuals.hpp"

namespace prostasim::diagnosis {

struct InsertionReportInputs {
  const InsertionMeasurements& measured;
  const DiagnosisResult& result;
  const std::vector<EffectSpec>& candidates;
  const InsertionResidualAnalysis& before;
  const InsertionResidualAnalysis& after;
  std::vector<std::string> written;  // files written (corrected model/scenario), for the story
};
nlohmann::json insertion_report_json(const InsertionReportInputs& inputs);
std::string insertion_story(const InsertionReportInputs& inputs);

}  // namespace prostasim::diagnosis
