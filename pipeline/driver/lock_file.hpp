#pragma once
// CASE/prostasim.lock.json: per stage, what its last successful run was made of (executable,
// parameters, command line, input hashes) and what it produced (output hashes); and, for a stage
// whose latest attempt failed, that failure (exit code, log, reason) until it next succeeds.
// Rewritten atomically after each stage ends, so an interrupted run leaves the previous valid file.
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

namespace prostasim::driver {

class LockFile {
 public:
  explicit LockFile(std::filesystem::path path);  // loads; a missing file means "nothing done"

  const nlohmann::json* find(const std::string& stage) const;
  void record(const std::string& stage, const nlohmann::json& entry);  // clears its failure; save()
  void forget(const std::string& stage);                                // both; then save()
  // The latest attempt failed: {exit_code, exit, reason, log, failed_at}. Kept apart from the
  // successful record, which still says what the outputs were made of when they last existed.
  const nlohmann::json* find_failure(const std::string& stage) const;
  void record_failure(const std::string& stage, const nlohmann::json& failure);  // then save()
  void save() const;
  const std::filesystem::path& path() const { return path_; }
  const nlohmann::json& stages() const { return stages_; }
  // Set when the file existed but could not be read; every stage then counts as never run.
  const std::string& load_problem() const { return load_problem_; }

 private:
  std::filesystem::path path_;
  nlohmann::json stages_ = nlohmann::json::object();
  nlohmann::json failures_ = nlohmann::json::object();
  std::string load_problem_;
};

}  // namespace prostasim::driver
