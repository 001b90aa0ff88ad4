#pragma once
// `prostasim report`: one self-contained HTML page for a case (figures embedded as base64,
// tables from whichever stage reports exist), readable in any browser without the case folder.
#include <filesystem>

#include "pipeline_spec.hpp"

namespace prostasim::driver {

// Writes CASE/report.html atomically (or `output` when given) and returns its path.
std::filesystem::path write_report(const PipelineSpec& spec, const std::filesystem::path& output);

}  // namespace prostasim::driver
