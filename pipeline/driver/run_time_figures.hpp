#pragma once
// Stages write how long they took and how much memory they used into their JSON reports
// (summary.json, diagnosis.json, mesh_quality.json ...). Those figures change on every run, so a
// rerun that reproduced every result would otherwise hash differently and mark everything
// downstream stale. The driver's content hash of a JSON file therefore leaves them out.
#include <filesystem>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

namespace prostasim::driver {

// True for a key that holds a run-time figure, at any depth: `timings`, `wall_s`,
// `wall_time_s`, `run_seconds`, `elastic_run_seconds`, `seconds`, `peak_memory_mib`, and
// `time_s` when it is an object (a table of phase timings; a number or an array named `time_s`
// is simulated time and is kept).
bool is_run_time_figure(const std::string& key, const nlohmann::json& value);

// The JSON without its run-time figures (recursively).
nlohmann::json without_run_time_figures(const nlohmann::json& document);

// SHA-256 of the file's JSON without run-time figures, in canonical form (sorted keys, compact);
// nullopt when the file is not valid JSON (it is then hashed byte for byte).
std::optional<std::string> json_content_sha256(const std::filesystem::path& path);

}  // namespace prostasim::driver
