#include "lock_file.hpp"

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"

namespace prostasim::driver {
namespace fs = std::filesystem;
using nlohmann::json;

LockFile::LockFile(fs::path path) : path_(std::move(path)) {
  if (!fs::exists(path_)) return;
  try {
    const json loaded = read_json_file(path_);
    if (!loaded.is_object() || loaded.value("version", 0) != 1 || !loaded.contains("stages") ||
        !loaded.at("stages").is_object())
      throw std::runtime_error("not a version 1 prostasim lock file");
    stages_ = loaded.at("stages");
    if (loaded.contains("failures") && loaded.at("failures").is_object()) failures_ = loaded.at("failures");
  } catch (const std::exception& e) {
    load_problem_ = fmt::format("{} is unreadable ({}); every stage counts as never run",
                                path_.string(), e.what());
  }
}

const json* LockFile::find(const std::string& stage) const {
  auto found = stages_.find(stage);
  return found == stages_.end() ? nullptr : &*found;
}

const json* LockFile::find_failure(const std::string& stage) const {
  auto found = failures_.find(stage);
  return found == failures_.end() ? nullptr : &*found;
}

void LockFile::record(const std::string& stage, const json& entry) {
  stages_[stage] = entry;
  failures_.erase(stage);
  save();
}

void LockFile::record_failure(const std::string& stage, const json& failure) {
  failures_[stage] = failure;
  save();
}

void LockFile::forget(const std::string& stage) {
  const bool had_record = stages_.erase(stage) > 0;
  if (failures_.erase(stage) > 0 || had_record) save();
}

void LockFile::save() const {
  write_json_atomic(path_, json{{"version", 1},
                                {"note", "written by prostasim after each stage completes; "
                                         "do not edit"},
                                {"stages", stages_},
                                {"failures", failures_}});
}

}  // namespace prostasim::driver
