#include "lock_file.hpp"

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"

namespace prostasim::driver {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Why a stage's record cannot be trusted, or "" when every field the driver reads has its type:
// a hand-edited or damaged entry then means "never run" for that stage, not a type error later.
std::string record_problem(const json& record) {
  if (!record.is_object()) return "not an object";
  const auto wrong = [&](const char* key, bool (json::*is)() const noexcept) {
    return record.contains(key) && !(record.at(key).*is)();
  };
  if (wrong("executable", &json::is_object) ||
      (record.contains("executable") && record["executable"].contains("sha256") &&
       !record["executable"]["sha256"].is_string()))
    return "executable is not {path, sha256}";
  if (wrong("parameters", &json::is_object)) return "parameters is not an object";
  if (wrong("command", &json::is_array)) return "command is not a list";
  if (record.contains("command"))
    for (const json& word : record["command"])
      if (!word.is_string()) return "command holds a non-string";
  if (wrong("inputs", &json::is_object)) return "inputs is not an object";
  if (record.contains("inputs"))
    for (const auto& [name, input] : record["inputs"].items())
      if (!input.is_object() || (input.contains("sha256") && !input["sha256"].is_string()))
        return "input " + name + " is not {path, sha256}";
  if (wrong("outputs", &json::is_object)) return "outputs is not an object";
  if (record.contains("outputs"))
    for (const auto& [path, digest] : record["outputs"].items())
      if (!digest.is_string()) return "output " + path + " has no digest string";
  for (const char* key : {"completed_at", "log"})
    if (wrong(key, &json::is_string)) return std::string(key) + " is not a string";
  if (wrong("duration_s", &json::is_number)) return "duration_s is not a number";
  return "";
}

std::string failure_problem(const json& failure) {
  if (!failure.is_object()) return "not an object";
  for (const char* key : {"exit", "reason", "log", "failed_at"})
    if (failure.contains(key) && !failure.at(key).is_string()) return std::string(key) + " is not a string";
  if (failure.contains("exit_code") && !failure.at("exit_code").is_number_integer() &&
      !failure.at("exit_code").is_null())  // null: killed by a signal
    return "exit_code is not an integer";
  return "";
}

// Keeps the entries of `section` whose problem() is empty; names the others in `problems`.
json well_formed_entries(const json& section, std::string (*problem)(const json&), const char* what,
                         std::string& problems) {
  json kept = json::object();
  for (const auto& [stage, entry] : section.items()) {
    const std::string why = problem(entry);
    if (why.empty())
      kept[stage] = entry;
    else
      problems += fmt::format("{}{} of stage {} ({})", problems.empty() ? "" : "; ", what, stage, why);
  }
  return kept;
}

}  // namespace

LockFile::LockFile(fs::path path) : path_(std::move(path)) {
  if (!fs::exists(path_)) return;
  try {
    const json loaded = pipeline::read_json_file(path_);
    if (!loaded.is_object() || loaded.value("version", 0) != 1 || !loaded.contains("stages") ||
        !loaded.at("stages").is_object())
      throw std::runtime_error("not a version 1 prostasim lock file");
    std::string problems;
    stages_ = well_formed_entries(loaded.at("stages"), record_problem, "the record", problems);
    if (loaded.contains("failures") && loaded.at("failures").is_object())
      failures_ = well_formed_entries(loaded.at("failures"), failure_problem, "the failure", problems);
    if (!problems.empty())
      load_problem_ = fmt::format("{}: ignored {}: that stage counts as never run", path_.string(), problems);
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
  pipeline::write_json_atomic(path_, json{{"version", 1},
                                {"note", "written by prostasim after each stage completes; "
                                         "do not edit"},
                                {"stages", stages_},
                                {"failures", failures_}});
}

}  // namespace prostasim::driver
