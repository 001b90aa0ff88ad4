#pragma once
// Is a stage up to date, and if not, why (in words a person reads)?
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "hash_cache.hpp"
#include "pipeline_spec.hpp"

namespace prostasim::driver {

struct StageCheck {
  // What a run now would record (executable, parameters, command, input hashes; no outputs).
  nlohmann::json planned = nlohmann::json::object();
  std::vector<std::string> reasons;         // empty: up to date
  std::vector<std::string> missing_inputs;  // declared paths that do not exist now
  bool up_to_date() const { return reasons.empty(); }
};

// Compares the stage as declared now, its inputs and outputs on disk, with its lock record
// (nullptr: never run) and its recorded failure (nullptr: the latest attempt did not fail).
// Inputs that are missing are listed, not hashed.
StageCheck check_stage(const StageSpec& stage, const PipelineSpec& spec,
                       const nlohmann::json* record, HashCache& hashes,
                       const nlohmann::json* failure = nullptr);

// "last run failed: exit code 3, bad input: <reason>; log logs/mesh-....log"
std::string failure_text(const nlohmann::json& failure);

// Output hashes for the record after a successful run; empty map entries for missing outputs.
nlohmann::json hash_outputs(const StageSpec& stage, const PipelineSpec& spec, HashCache& hashes);

// The command as recorded: the data folder written as {data}, so a moved checkout or case
// does not count as a change.
std::vector<std::string> recorded_command(const std::vector<std::string>& argv);

}  // namespace prostasim::driver
