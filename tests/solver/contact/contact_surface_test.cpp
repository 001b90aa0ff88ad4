// Boundary triangles and contact sample points on a box: outward normals, total area, counts.
#include <gtest/gtest.h>

#include "prostasim/contact/contact_surface.hpp"
#include "prostasim/meshing/box_mesh.hpp"

using namespace prostasim;
using namespace prostasim::contact;

TEST(ContactSurface, BoxBoundaryHasOutwardNormalsAndItsArea) {
  meshing::BoxMeshOptions o;
  o.size_mm = {4, 3, 2};
  o.nx = 4;
  o.ny = 3;
  o.nz = 2;
  const meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
  const auto tris = boundary_triangles(mesh, {});
  double area = 0.0;
  const Eigen::Vector3d centre(2, 1.5, 1);
  for (const auto& t : tris) {
    area += t.area_mm2;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int n : t.nodes) c += mesh.nodes[n] / 3.0;
    EXPECT_GT(t.outward_normal.dot(c - centre), 0.0);
  }
  EXPECT_NEAR(area, 2 * (4 * 3 + 4 * 2 + 3 * 2), 1e-9);
  // 2 triangles per boundary square, squares on 6 faces.
  EXPECT_EQ(tris.size(), 2u * 2u * (4 * 3 + 4 * 2 + 3 * 2));
}

TEST(ContactSurface, SamplesAreSharedAndWeighted) {
  meshing::BoxMeshOptions o;
  o.size_mm = {1, 1, 1};
  o.nx = o.ny = o.nz = 1;
  const meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
  std::vector<int> top;
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n)
    if (mesh.nodes[n].z() > 0.5) top.push_back(static_cast<int>(n));
  const auto tris = boundary_triangles(mesh, top);
  ASSERT_EQ(tris.size(), 2u);
  // Subdivision 1: the 4 nodes; 2: + 5 edge midpoints (4 sides and the shared diagonal).
  EXPECT_EQ(sample_surface_points(mesh, tris, 1).size(), 4u);
  const auto points = sample_surface_points(mesh, tris, 2);
  EXPECT_EQ(points.size(), 9u);
  for (const auto& p : points) {
    EXPECT_NEAR(p.position_mm.z(), 1.0, 1e-12);
    EXPECT_NEAR((p.outward_normal - Eigen::Vector3d(0, 0, 1)).norm(), 0.0, 1e-12);
    double sum = 0;
    for (double w : p.weights) sum += w;
    EXPECT_NEAR(sum, 1.0, 1e-12);
  }
}
