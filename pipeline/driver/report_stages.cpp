#include "report_stages.hpp"

#include <algorithm>
#include <fstream>

#include "hash_cache.hpp"
#include "lock_file.hpp"
#include "stage_graph.hpp"
#include "staleness.hpp"

namespace prostasim::driver {
namespace fs = std::filesystem;

namespace {

// Logs are named STAGE-YYYYmmdd-HHMMSS[.mmm].log, so name order is time order.
std::vector<fs::path> logs_of(const fs::path& case_dir, const std::string& stage) {
  std::vector<fs::path> logs;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(case_dir / "logs", ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(stage + "-", 0) == 0 && entry.path().extension() == ".log" && name.size() > stage.size() + 1 &&
        std::isdigit(static_cast<unsigned char>(name[stage.size() + 1])))
      logs.push_back(entry.path());
  }
  std::sort(logs.begin(), logs.end());
  return logs;
}

std::string last_line(const fs::path& path) {
  std::ifstream in(path);
  std::string line, last;
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  return last;
}

}  // namespace

std::vector<ReportStage> report_stages(const PipelineSpec& spec, const fs::path& report_target) {
  LockFile lock(spec.case_dir / "prostasim.lock.json");
  // Read-only: the cache is not saved, so writing the page never races a running driver.
  HashCache hashes(spec.case_dir / ".prostasim" / "hash_cache.json");
  std::vector<ReportStage> out;
  for (const auto& name : plan_order(spec, {})) {
    const StageSpec* stage = spec.find(name);
    if (!stage) continue;
    ReportStage s;
    s.name = name;
    s.description = stage->description;
    s.program = fs::path(stage->executable).filename().string();
    for (const auto& [key, path] : stage->outputs) {
      s.outputs.push_back(path);
      if (spec.resolve(path) == fs::absolute(report_target).lexically_normal()) s.writes_report = true;
    }
    const nlohmann::json* record = lock.find(name);
    s.recorded = record != nullptr;
    std::string recorded_log;
    if (record) {
      s.completed_at = record->value("completed_at", "");
      s.duration_s = record->value("duration_s", 0.0);
      recorded_log = record->value("log", "");
      if (!recorded_log.empty() && fs::exists(spec.resolve(recorded_log))) s.log = recorded_log;
    }
    if (!s.writes_report) {
      try {
        s.stale_reasons = check_stage(*stage, spec, record, hashes, lock.find_failure(name)).reasons;
      } catch (const std::exception& e) {
        s.stale_reasons = {std::string("cannot be checked: ") + e.what()};
      }
    }
    // The latest attempt failed: the lock says how (exit code, the stage's last error line, log).
    const auto logs = logs_of(spec.case_dir, name);
    if (const nlohmann::json* failure = lock.find_failure(name)) {
      s.failed_log = failure->value("log", "");
      const std::string reason = failure->value("reason", "");
      s.failure = failure->value("exit", std::string("failed")) + (reason.empty() ? "" : ": " + reason);
      if (s.log.empty() && !record) s.log = s.failed_log;
    } else if (!logs.empty()) {
      // A lock written before failures were recorded: a newer log ending "# failed ..." tells.
      const fs::path newest = logs.back();
      const std::string newest_rel = fs::relative(newest, spec.case_dir).string();
      const std::string tail = last_line(newest);
      if (newest_rel != recorded_log && tail.rfind("# failed", 0) == 0) {
        s.failed_log = newest_rel;
        s.failure = tail.substr(2);
      }
      if (s.log.empty() && !record) s.log = newest_rel;
    }
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace prostasim::driver
