#pragma once
// The tissue side of a contact: points on boundary triangles of the mesh (a node set such as
// "rectal_lumen" picks the surface), each a barycentric combination of the triangle's nodes, so
// a contact row is n . sum_a w_a u(node_a).
#include <array>
#include <string>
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

// Where a contact point between the nodes lies in the reference configuration.
enum class SurfaceShape {
  // On the flat triangle: a point between the nodes of a curved surface sits inside it by the
  // facet's sag, R (1 - cos(h / 2R)) ~ h^2 / 8R (0.56 mm for 7 mm facets on a lumen of radius
  // 11 mm), which differs from one mesh of the same segmentation to the next.
  facets,
  // On a curved (Phong) interpolation through the nodes: the flat point moved by half the mean of
  // its projections onto the nodes' tangent planes, x = p - 1/2 sum_a w_a ((p - X_a) . n_a) n_a,
  // with n_a the angle-weighted normal of the node's triangles. A shape factor of 1/2 reproduces a
  // quadratic surface at the edge midpoints (the usual 3/4 overshoots it), so the sag falls to
  // O(h^3). The point moves with sum_a w_a u_a as before: only its reference position changes.
  // The guide's default (scenario::GuideSettings).
  curved
};

// Contact points on the triangles: a barycentric grid with `subdivision` intervals per edge
// (1 = the nodes only, 2 = nodes and edge midpoints, ...). Shared points appear once.
std::vector<SurfacePoint> sample_surface_points(const meshing::TetMesh& mesh,
                                                const std::vector<BoundaryTriangle>& triangles,
                                                int subdivision, SurfaceShape shape = SurfaceShape::facets);

// "facets" or "curved"; anything else is an InputError naming `setting`.
SurfaceShape surface_shape_from_name(const std::string& name, const std::string& setting);
const char* surface_shape_name(SurfaceShape shape);

}  // namespace prostasim::contact
