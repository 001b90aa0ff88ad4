#include <fmt/format.h>

#include "prostasim/meshing/mesh_io.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::meshing {

void write_node_sets(const std::filesystem::path& path, const NodeSets& sets) {
  nlohmann::json j;
  j["node_index_base"] = 0;
  j["sets"] = nlohmann::json::object();
  for (const auto& [name, nodes] : sets.sets) j["sets"][name] = nodes;
  pipeline::write_json_atomic(path, j);
}

NodeSets read_node_sets(const std::filesystem::path& path) {
  const nlohmann::json j = pipeline::read_json_file(path);
  PROSTASIM_CHECK(j.is_object() && j.contains("sets") && j["sets"].is_object(), pipeline::InputError,
                  fmt::format("{}: expected an object with \"sets\": {{name: [node indices]}}",
                              path.string()));
  NodeSets out;
  for (auto it = j["sets"].begin(); it != j["sets"].end(); ++it) {
    PROSTASIM_CHECK(it->is_array(), pipeline::InputError,
                    fmt::format("{}: set \"{}\" is not an array", path.string(), it.key()));
    std::vector<int> nodes;
    for (const auto& v : *it) {
      PROSTASIM_CHECK(v.is_number_integer() && v.get<long long>() >= 0, pipeline::InputError,
                      fmt::format("{}: set \"{}\" holds a value that is not a node index",
                                  path.string(), it.key()));
      nodes.push_back(v.get<int>());
    }
    out.sets[it.key()] = std::move(nodes);
  }
  return out;
}

}  // namespace prostasim::meshing
