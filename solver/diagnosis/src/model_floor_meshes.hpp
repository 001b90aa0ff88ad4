#pragma once
// The model floor's refined meshes, one at a time: the estimate of the floor and the mesh gains
// (mesh_gain.cpp) load the same cached mesh and keep their predictions beside it under one key.

#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/diagnosis/model_floor.hpp"
#include "prostasim/diagnosis/truth_model.hpp"

namespace prostasim::diagnosis {

// Where the floor keeps its refined meshes and predictions: options.dir or OUT/model_floor.
std::filesystem::path floor_cache_dir(const ModelFloorOptions& options, const std::filesystem::path& out_dir);

struct RefinedMesh {
  TruthModel mesh;                // the refined mesh's model (fine-mesh truth machinery, cached)
  nlohmann::json prediction_key;  // the experiment, the model's and the refined mesh's hashes
  std::filesystem::path dir;      // the mesh's folder, where its predictions are cached
  long long seed = 0;
};

// The k-th refined mesh (seed options.seed + k, or the model mesh's + 100 + k), meshed or reused.
RefinedMesh refined_mesh(const ModelFloorOptions& options, const std::string& model_path,
                         const std::filesystem::path& out_dir, int k, const nlohmann::json& key);

// A prediction as kept in the cache's JSON, and back.
inline nlohmann::json vector_json(const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }
inline Eigen::VectorXd vector_of(const nlohmann::json& j) {
  const auto v = j.get<std::vector<double>>();
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

}  // namespace prostasim::diagnosis
