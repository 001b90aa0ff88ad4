#include "run_time_figures.hpp"

#include <array>
#include <fstream>

#include "prostasim/pipeline/hashing.hpp"

namespace prostasim::driver {
using nlohmann::json;

bool is_run_time_figure(const std::string& key, const json& value) {
  static const std::array<const char*, 7> kNames = {
      "timings", "wall_s", "wall_time_s", "run_seconds", "elastic_run_seconds", "seconds",
      "peak_memory_mib"};
  for (const char* name : kNames)
    if (key == name) return true;
  return key == "time_s" && value.is_object();
}

json without_run_time_figures(const json& document) {
  if (document.is_array()) {
    json out = json::array();
    for (const auto& item : document) out.push_back(without_run_time_figures(item));
    return out;
  }
  if (!document.is_object()) return document;
  json out = json::object();
  for (auto it = document.begin(); it != document.end(); ++it)
    if (!is_run_time_figure(it.key(), it.value())) out[it.key()] = without_run_time_figures(it.value());
  return out;
}

std::optional<std::string> json_content_sha256(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  const json document = json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (document.is_discarded()) return std::nullopt;
  // A prefix keeps these digests apart from byte digests of the same text.
  return pipeline::sha256_hex("json without run-time figures\n" + without_run_time_figures(document).dump());
}

}  // namespace prostasim::driver
