#pragma once
// One section per stage: its state and log, its key figures (numbers tied to their JSON files),
// links to what it wrote and its figures.
#include <string>
#include <vector>

#include "report_case.hpp"
#include "report_sources.hpp"
#include "report_stages.hpp"

namespace prostasim::driver {

std::string stage_sections_html(ReportSources& sources, const ReportCase& report_case,
                                const std::vector<ReportStage>& stages);

// The table of every stage: state, last completion, duration, log.
std::string stage_table_html(const ReportSources& sources, const std::vector<ReportStage>& stages);

}  // namespace prostasim::driver
