// Boundary triangles and contact sample points on a box: outward normals, total area, counts; the
// curved points on a box whose top is bent onto a cylinder.
#include <gtest/gtest.h>

#include "prostasim/contact/contact_surface.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/meshing/box_mesh.hpp"

#include <cmath>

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

// The top of a 20 x 4 x 4 mm box bent onto a cylinder of radius 30 mm (axis along y): the nodes lie
// on it, the flat facets' points between them sag inside by ~h^2 / 8R, the curved points follow it.
TEST(ContactSurface, CurvedPointsFollowTheSurfaceTheFacetsCut) {
  const double radius = 30.0;
  meshing::BoxMeshOptions o;
  o.size_mm = {20, 4, 4};
  o.nx = 10;
  o.ny = 2;
  o.nz = 2;
  meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
  std::vector<int> top;
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n) {
    Eigen::Vector3d& x = mesh.nodes[n];
    const double dx = x.x() - 10.0;
    x.z() += (std::sqrt(radius * radius - dx * dx) - radius) * x.z() / 4.0;
    if (std::abs(std::hypot(dx, x.z() + radius - 4.0) - radius) < 1e-9)
      top.push_back(static_cast<int>(n));
  }
  const auto tris = boundary_triangles(mesh, top);
  ASSERT_EQ(tris.size(), 2u * 10u * 2u);
  auto off_cylinder = [&](const SurfacePoint& p) {
    return std::hypot(p.position_mm.x() - 10.0, p.position_mm.z() + radius - 4.0) - radius;
  };
  for (int k : {2, 4}) {
    const auto facets = sample_surface_points(mesh, tris, k);
    const auto curved = sample_surface_points(mesh, tris, k, SurfaceShape::curved);
    ASSERT_EQ(facets.size(), curved.size());
    double facet_worst = 0.0, curved_worst = 0.0;
    for (std::size_t i = 0; i < facets.size(); ++i) {
      ASSERT_EQ(facets[i].nodes, curved[i].nodes);
      ASSERT_EQ(facets[i].weights, curved[i].weights);
      if (facets[i].nodes.size() == 1) {
        // The nodes stay where they are.
        EXPECT_EQ(facets[i].position_mm, curved[i].position_mm);
        continue;
      }
      // A node on the patch's rim (x = 0 or 20) has the normal of its one strip of facets, tilted
      // by h / 2R: the points next to it are curved only half-way there. Nowhere worse than facets.
      EXPECT_LE(std::abs(off_cylinder(curved[i])), std::abs(off_cylinder(facets[i])) + 1e-12);
      bool on_rim = false;
      for (int n : facets[i].nodes) on_rim |= mesh.nodes[n].x() < 1e-9 || mesh.nodes[n].x() > 20.0 - 1e-9;
      if (on_rim) continue;
      facet_worst = std::max(facet_worst, std::abs(off_cylinder(facets[i])));
      curved_worst = std::max(curved_worst, std::abs(off_cylinder(curved[i])));
    }
    // Edges spanning 2 mm across the axis: an edge midpoint's sag is R (1 - cos(h / 2R)) = 0.0167 mm
    // at the crown, 0.0188 mm where the surface is 19.5 degrees steep (h = 2.12 mm there).
    EXPECT_GT(facet_worst, 0.016) << "subdivision " << k;
    EXPECT_LT(facet_worst, 0.02) << "subdivision " << k;
    EXPECT_LT(curved_worst, facet_worst / 10.0) << "subdivision " << k << ": facets " << facet_worst;
  }
  EXPECT_THROW(surface_shape_from_name("smooth", "guide.contact.surface_shape"), pipeline::InputError);
  EXPECT_EQ(surface_shape_from_name(surface_shape_name(SurfaceShape::curved), "x"), SurfaceShape::curved);
}
