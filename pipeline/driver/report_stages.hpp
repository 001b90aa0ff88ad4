#pragma once
// Each stage of a case as the report states it: when it last completed, whether it is up to
// date now (and why not), and whether a later attempt failed, with the logs to read.
#include <filesystem>
#include <string>
#include <vector>

#include "pipeline_spec.hpp"

namespace prostasim::driver {

struct ReportStage {
  std::string name, description, program;
  std::vector<std::string> outputs;  // declared output paths, relative to the case
  bool recorded = false;             // a successful run is in the lock file
  std::vector<std::string> stale_reasons;
  std::string completed_at;
  double duration_s = 0.0;
  std::string log;             // log of the recorded run (relative to the case), if present
  std::string failed_log;      // newest log of a failed attempt after the recorded run
  std::string failure;         // that log's last line ("# failed after 0.66 s: exit code 2, ...")
  bool writes_report = false;  // the stage that writes this very page (not judged by it)
};

// In plan order. `report_target` is the page being written: the stage that outputs it is
// marked, so the page does not call itself stale.
std::vector<ReportStage> report_stages(const PipelineSpec& spec, const std::filesystem::path& report_target);

}  // namespace prostasim::driver
