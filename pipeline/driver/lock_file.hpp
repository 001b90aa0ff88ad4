#pragma once
// CASE/prostasim.lock.json: per stage, what its last successful run was made of (executable,
// parameters, command line, input hashes) and what it produced (output hashes). Rewritten
// atomically after each stage completes, so an interrupted run leaves the previous valid file.
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

namespace prostasim::driver {

class LockFile {
 public:
  explicit LockFile(std::filesystem::path path);  // loads; a missing file means "nothing done"

  const nlohmann::json* find(const std::string& stage) const;
  void record(const std::string& stage, const nlohmann::json& entry);  // then save()
  void forget(const std::string& stage);                                // then save()
  void save() const;
  const std::filesystem::path& path() const { return path_; }
  const nlohmann::json& stages() const { return stages_; }
  // Set when the file existed but could not be read; every stage then counts as never run.
  const std::string& load_problem() const { return load_problem_; }

 private:
  std::filesystem::path path_;
  nlohmann::json stages_ = nlohmann::json::object();
  std::string load_problem_;
};

}  // namespace prostasim::driver
