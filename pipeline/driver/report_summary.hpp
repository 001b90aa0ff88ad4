#pragma once
// The report's first screen: the case, each experiment's error against the measurement, what
// each diagnosis named and how much the gap shrank, and warnings in plain words with their logs.
#include <string>
#include <vector>

#include "report_case.hpp"
#include "report_sources.hpp"
#include "report_stages.hpp"

namespace prostasim::driver {

// The study the model reproduces (paper: indentation marker RMSE, insertion tip RMSE and peak).
constexpr double kStudyMarkerRmseMm = 0.36;
constexpr double kStudyTipRmseMm = 0.14;
constexpr double kStudyTipPeakMm = 0.32;
constexpr double kStudyTipPeakDepthMm = 20.0;

std::string summary_html(ReportSources& sources, const ReportCase& report_case,
                         const std::vector<ReportStage>& stages,
                         const std::vector<std::string>& asset_notes);

// One line per named effect: "boundary_penalty: boundary_stiffness_kpa_per_mm = 0.997 ± 0.012".
std::string named_effects_html(ReportSources& sources, const std::string& diagnosis_json,
                               const std::string& truth_json);

}  // namespace prostasim::driver
