#pragma once
// The multi-material volume mesh every solver stage consumes.
// Nodes in world millimetres (RAS); every tetrahedron positively oriented
// (det[x1-x0, x2-x0, x3-x0] > 0) and tagged with the canonical organ id of its subdomain.
#include <array>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace prostasim::meshing {

struct TetMesh {
  std::vector<Eigen::Vector3d> nodes;
  std::vector<std::array<int, 4>> tets;
  std::vector<int> tet_organ;                 // canonical organ id per tetrahedron
  std::map<int, std::string> organ_names;     // id -> organ name (physical group names in MSH)

  std::size_t node_count() const { return nodes.size(); }
  std::size_t tet_count() const { return tets.size(); }
};

// Named node sets written beside the mesh (node_sets.json: {"sets": {"name": [node indices]}}):
//   "rigid:<organ>" nodes touching each rigid organ, "outer_boundary", "rectal_lumen".
struct NodeSets {
  std::map<std::string, std::vector<int>> sets;
};

}  // namespace prostasim::meshing
