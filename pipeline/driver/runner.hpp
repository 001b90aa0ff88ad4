#pragma once
// Runs the stages of a case as child processes, in dependency order, up to N at a time.
#include <string>
#include <vector>

#include "pipeline_spec.hpp"

namespace prostasim::driver {

struct RunOptions {
  std::vector<std::string> targets;  // empty: every stage
  int jobs = 1;
  bool force = false;    // rerun the targets (all stages when none named) even when up to date
  bool dry_run = false;  // print what would run and why; run nothing, write nothing
};

// Driver exit codes (documented in docs/driver.md).
enum DriverExit : int {
  kExitOk = 0,
  kExitStageFailed = 1,
  kExitUsage = 2,
  kExitBadPipeline = 3,
  kExitCaseBusy = 4,
  kExitInterrupted = 130,
};

// Returns a DriverExit code (kExitInterrupted + 13 for SIGTERM, as shells report it).
int run_pipeline(const PipelineSpec& spec, const RunOptions& options);

// One line per stage: "up to date" or "stale: reason; reason". Returns 0.
int print_status(const PipelineSpec& spec, bool as_json);

// Records a run made by another engine (the Snakemake export) in the lock, as `run` would have:
// exit code 0 with every output present: a successful record; otherwise a failure with the
// log's last error line. Returns 0, or kExitStageFailed when the outputs are incomplete.
int record_external_run(const PipelineSpec& spec, const std::string& stage, int exit_code,
                        const std::string& log);

// Removes the outputs of the named stages (all when none) and forgets their records.
int clean_stages(const PipelineSpec& spec, const std::vector<std::string>& names);

}  // namespace prostasim::driver
