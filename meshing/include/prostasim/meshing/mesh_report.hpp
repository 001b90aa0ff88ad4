#pragma once
// What the mesh stage reports: mesh_quality.json (quality, the criteria used, the size trials,
// the optimisation, slivers, node-set sizes, the simulation memory estimate, timings) and the
// plain-text summary mesh_quality.txt.
#include <string>

#include <nlohmann/json.hpp>

#include "prostasim/meshing/mesh_quality.hpp"
#include "prostasim/meshing/tet_mesh.hpp"
#include "prostasim/meshing/volume_mesher.hpp"

namespace prostasim::meshing {

struct MeshRunFigures {
  bool optimise = true;
  double meshing_seconds = 0;
  double peak_memory_mib = 0;
  double simulate_peak_memory_estimate_mib = 0;
};

nlohmann::json mesh_quality_report(const std::string& input, const MeshSettings& settings,
                                   const VolumeMeshResult& result, const MeshQuality& quality,
                                   const NodeSets& node_sets, const MeshRunFigures& run);
std::string mesh_quality_summary(const VolumeMeshResult& result, const MeshQuality& quality,
                                 const NodeSets& node_sets, const MeshRunFigures& run);

}  // namespace prostasim::meshing
