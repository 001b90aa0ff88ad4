#pragma once
// The tissue side of a contact: points on boundary triangles of the mesh (a node set such as
// "rectal_lumen" picks the surface), each a barycentric combination of the triangle's nodes, so
// a contact row is n . sum_a w_a u(node_a).
#include <array>
#include <vector>

#include <Eigen/Core>

#include "prostasim/meshing/tet_mesh.hpp"

namespace prostasim::contact {

struct BoundaryTriangle {
  std::array<int, 3> nodes{};  // ordered so the normal points out of the tissue
  int tet = -1;
  Eigen::Vector3d outward_normal = Eigen::Vector3d::Zero();  // unit
  double area_mm2 = 0.0;
};

// Faces of exactly one tetrahedron (ids in `tets`, empty = all) whose three nodes are all in
// `node_set` (sorted or not; empty = every boundary face).
std::vector<BoundaryTriangle> boundary_triangles(const meshing::TetMesh& mesh, const std::vector<int>& node_set,
                                                 const std::vector<int>& tets = {});

struct SurfacePoint {
  std::vector<int> nodes;       // 1 (a mesh node), 2 (an edge point) or 3 (inside a triangle)
  std::vector<double> weights;  // barycentric, sum 1
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d outward_normal = Eigen::Vector3d::Zero();  // area-weighted over touching faces
};

// Contact points on the triangles: a barycentric grid with `subdivision` intervals per edge
// (1 = the nodes only, 2 = nodes and edge midpoints, ...). Shared points appear once.
std::vector<SurfacePoint> sample_surface_points(const meshing::TetMesh& mesh,
                                                const std::vector<BoundaryTriangle>& triangles,
                                                int subdivision);

}  // namespace prostasim::contact
