#pragma once
// `prostasim report` (and the pipeline's report stage): CASE/report.html, the summary first
// (one screen), a 3D view of the model (three.js), curves over time, one section per stage and
// every JSON report collapsed at the end. Its assets (three.js from Debian's libjs-three, the
// view's data, the curves) go into report_files/ beside it; the page opens from disk with no
// server and no network.
#include <filesystem>

#include "pipeline_spec.hpp"

namespace prostasim::driver {

// Writes CASE/report.html (or `output`) and its report_files/ folder, both atomically, and
// returns the page's path.
std::filesystem::path write_report(const PipelineSpec& spec, const std::filesystem::path& output);

}  // namespace prostasim::driver
