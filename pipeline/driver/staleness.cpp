#include "staleness.hpp"

#include <fmt/format.h>

#include "command_line.hpp"
#include "prostasim/pipeline/stage.hpp"

namespace prostasim::driver {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {
std::string value_text(const json& value) { return value.is_string() ? value.dump() : value.dump(); }

void compare_parameters(const json& before, const json& now, std::vector<std::string>& reasons) {
  for (auto it = now.begin(); it != now.end(); ++it) {
    if (!before.contains(it.key()))
      reasons.push_back(fmt::format("parameter {} added ({})", it.key(), value_text(*it)));
    else if (before.at(it.key()) != *it)
      reasons.push_back(fmt::format("parameter {} changed {} -> {}", it.key(),
                                    value_text(before.at(it.key())), value_text(*it)));
  }
  for (auto it = before.begin(); it != before.end(); ++it)
    if (!now.contains(it.key()))
      reasons.push_back(fmt::format("parameter {} removed (was {})", it.key(), value_text(*it)));
}
}  // namespace

std::vector<std::string> recorded_command(const std::vector<std::string>& argv) {
  const std::string data = pipeline::data_dir();
  std::vector<std::string> out;
  for (size_t i = 1; i < argv.size(); ++i) {  // the executable is recorded by content instead
    std::string argument = argv[i];
    for (size_t at = argument.find(data); !data.empty() && at != std::string::npos;
         at = argument.find(data, at + 6))
      argument.replace(at, data.size(), "{data}");
    out.push_back(argument);
  }
  return out;
}

json hash_outputs(const StageSpec& stage, const PipelineSpec& spec, HashCache& hashes) {
  json outputs = json::object();
  for (const auto& [name, path] : stage.outputs) outputs[path] = hashes.hash(spec.resolve(path));
  return outputs;
}

std::string failure_text(const json& failure) {
  const std::string reason = failure.value("reason", std::string());
  const std::string log = failure.value("log", std::string());
  return fmt::format("last run failed: {}{}{}", failure.value("exit", std::string("failed")),
                     reason.empty() ? "" : ": " + reason, log.empty() ? "" : "; log " + log);
}

StageCheck check_stage(const StageSpec& stage, const PipelineSpec& spec, const json* record,
                       HashCache& hashes, const json* failure) {
  StageCheck check;
  const std::string exe_name = stage.executable_path.filename().string();
  const std::string exe_hash =
      stage.executable_problem.empty() ? hashes.hash(stage.executable_path) : "";
  check.planned["executable"] = {{"path", stage.executable_path.string()}, {"sha256", exe_hash}};
  check.planned["parameters"] = stage.parameters;
  json inputs = json::object();
  for (const auto& [name, path] : stage.inputs) {
    const fs::path resolved = spec.resolve(path);
    std::string digest;
    if (fs::exists(resolved))
      digest = hashes.hash(resolved);
    else
      check.missing_inputs.push_back(path);
    inputs[name] = {{"path", path}, {"sha256", digest}};
  }
  check.planned["inputs"] = inputs;
  try {
    check.planned["command"] = recorded_command(expand_command(stage));
  } catch (const PipelineError& e) {
    check.planned["command"] = json::array();
    check.reasons.push_back(e.what());
  }

  if (!stage.executable_problem.empty()) check.reasons.push_back(stage.executable_problem);
  if (failure) check.reasons.push_back(failure_text(*failure));
  if (!record) {
    if (!failure) check.reasons.push_back("never run");
    return check;
  }
  const json& before = *record;
  if (stage.executable_problem.empty() &&
      before.value("/executable/sha256"_json_pointer, std::string()) != exe_hash)
    check.reasons.push_back(fmt::format("executable {} changed", exe_name));
  compare_parameters(before.value("parameters", json::object()), stage.parameters, check.reasons);
  const json before_command = before.value("command", json::array());
  if (check.reasons.empty() && before_command != check.planned["command"])
    check.reasons.push_back(fmt::format("command line changed: was {}",
                                        shell_join(before_command.get<std::vector<std::string>>())));

  const json before_inputs = before.value("inputs", json::object());
  for (const auto& [name, path] : stage.inputs) {
    const std::string now = inputs[name]["sha256"];
    if (!before_inputs.contains(name)) {
      check.reasons.push_back(fmt::format("input {} ({}) is new", name, path));
    } else if (now.empty()) {
      check.reasons.push_back(fmt::format("input {} missing", path));
    } else if (before_inputs[name].value("sha256", std::string()) != now) {
      check.reasons.push_back(fmt::format("input {} changed", path));
    }
  }
  for (auto it = before_inputs.begin(); it != before_inputs.end(); ++it)
    if (!stage.inputs.count(it.key()))
      check.reasons.push_back(fmt::format("input {} no longer declared", it.key()));

  const json before_outputs = before.value("outputs", json::object());
  for (const auto& [name, path] : stage.outputs) {
    const fs::path resolved = spec.resolve(path);
    if (!fs::exists(resolved)) {
      check.reasons.push_back(fmt::format("output {} missing", path));
    } else if (!before_outputs.contains(path)) {
      check.reasons.push_back(fmt::format("output {} is new", path));
    } else if (before_outputs[path].get<std::string>() != hashes.hash(resolved)) {
      check.reasons.push_back(fmt::format("output {} was modified since the stage wrote it", path));
    }
  }
  return check;
}

}  // namespace prostasim::driver
