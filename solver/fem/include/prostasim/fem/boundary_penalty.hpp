#pragma once
// Penalty springs on boundary nodes (the study's springs on the phantom's outer edge).
// Each node of the chosen set gets K = k * A * P, with A its share of the boundary area (a third
// of every boundary triangle all of whose nodes are in the set) and, for direction
//   tangential: P = I - n n^T  (resists motion along the surface: "transversal" motion),
//   normal:     P = n n^T,     all: P = I,
// n the area-weighted outward unit normal at the node. k in kPa/mm = mN/mm^3, so K is in mN/mm.
#include <string>
#include <vector>

#include "prostasim/fem/elastic_body.hpp"
#include "prostasim/meshing/tet_mesh.hpp"

namespace prostasim::fem {

enum class PenaltyDirection { tangential, normal, all };
const char* to_string(PenaltyDirection direction);
PenaltyDirection penalty_direction_from_string(const std::string& text);  // throws InputError

struct BoundaryFacet {
  std::array<int, 3> nodes;
  Eigen::Vector3d normal_times_area;  // outward, |.| = area in mm^2
};
// Triangles that belong to exactly one tetrahedron, oriented outwards.
std::vector<BoundaryFacet> boundary_facets(const meshing::TetMesh& mesh);

std::vector<NodeSpring> boundary_penalty_springs(const meshing::TetMesh& mesh, const std::vector<int>& nodes,
                                                 double stiffness_per_area_kpa_per_mm,
                                                 PenaltyDirection direction);

}  // namespace prostasim::fem
