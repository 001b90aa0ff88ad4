#pragma once
// Structured tetrahedral meshes of a box, for verification tests and benchmarks without the
// meshing stage: nx * ny * nz hexahedra, each split into 6 (Kuhn) or 5 tetrahedra.
#include <cstdint>
#include <functional>

#include <Eigen/Core>

#include "prostasim/meshing/tet_mesh.hpp"

namespace prostasim::meshing {

enum class HexSplit { six, five };

struct BoxMeshOptions {
  Eigen::Vector3d origin_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d size_mm = Eigen::Vector3d::Ones();
  int nx = 2, ny = 2, nz = 2;
  HexSplit split = HexSplit::six;
  // Interior nodes are moved by up to jitter * (cell size) per axis (uniform, seeded); < 0.25
  // keeps every tetrahedron positively oriented for the six-tet split.
  double jitter = 0.0;
  std::uint64_t seed = 1;
  int organ_id = 1;
  const char* organ_name = "adipose";
};

// Every tetrahedron is positively oriented; organ ids all `organ_id` (re-tag with tet centroids).
TetMesh make_box_tet_mesh(const BoxMeshOptions& options);

// Sets tet_organ from a function of the tetrahedron centroid; names must cover the ids used.
void tag_tets_by_centroid(TetMesh& mesh, const std::function<int(const Eigen::Vector3d&)>& organ_of,
                          const std::map<int, std::string>& organ_names);

}  // namespace prostasim::meshing
