#pragma once
// Element quality of a tetrahedral mesh, computed in our own code (gmsh 4.8's API has none).
#include <array>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/meshing/tet_mesh.hpp"
#include "prostasim/meshing/volume_mesher.hpp"

namespace prostasim::meshing {

// det[b-a, c-a, d-a] / 6: positive for a positively oriented tetrahedron.
double signed_tet_volume(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                         const Eigen::Vector3d& c, const Eigen::Vector3d& d);
// The six interior dihedral angles (degrees) at edges 01, 02, 03, 12, 13, 23.
std::array<double, 6> dihedral_angles_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                          const Eigen::Vector3d& c, const Eigen::Vector3d& d);
// 3 * inradius / circumradius: 1 for the regular tetrahedron, 0 for a flat one.
double radius_ratio(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                    const Eigen::Vector3d& d);

struct LengthStats {
  long long count = 0;
  double min = 0, max = 0, mean = 0, stddev = 0;
};
LengthStats length_stats(const std::vector<double>& values);

struct OrganMeshQuality {
  int id = 0;
  std::string name;
  long long tets = 0;
  double volume_mm3 = 0;
  double voxel_volume_mm3 = 0;
  double volume_error = 0;  // (mesh - voxel) / voxel
  LengthStats surface_edges_mm;  // edges of the organ's boundary triangles
};

struct MeshQuality {
  long long nodes = 0, tets = 0, boundary_facets = 0;
  long long inverted = 0;  // signed volume <= 0
  double min_dihedral_deg = 0, max_dihedral_deg = 0, mean_dihedral_deg = 0;
  std::vector<long long> dihedral_histogram;  // 18 bins of 10 degrees over [0, 180]
  long long tets_below_5_deg = 0, tets_below_10_deg = 0, tets_below_12_deg = 0;
  double min_radius_ratio = 0, mean_radius_ratio = 0, max_radius_ratio = 0;
  std::vector<long long> radius_ratio_histogram;  // 10 bins over [0, 1]
  LengthStats surface_edges_mm;                   // all boundary-complex edges
  std::vector<OrganMeshQuality> organs;
};

// facets: the multi-material boundary complex (may be empty; then no surface statistics).
// organ_voxel_volume_mm3: organ id -> voxel volume to compare against.
MeshQuality compute_mesh_quality(const TetMesh& mesh, const std::vector<LabelledFacet>& facets,
                                 const std::map<int, double>& organ_voxel_volume_mm3);

nlohmann::json to_json(const MeshQuality& quality);
std::string quality_summary_text(const MeshQuality& quality);

}  // namespace prostasim::meshing
