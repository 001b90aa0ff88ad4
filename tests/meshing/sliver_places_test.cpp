// Where a tetrahedron below the minimum dihedral sits (organ boundaries, junctions, the image's
// box), on two tetrahedra whose faces are known.
#include <gtest/gtest.h>

// A private header of the meshing library (the places only matter to its sliver report).
#include "../../meshing/src/sliver_places.hpp"

namespace prostasim::meshing::detail {
namespace {

// Tetrahedron 0 (organ 2) and tetrahedron 1 (organ 1) share the face {1, 2, 3}; every other face
// is on the outside. With `boundaries` the boundary complex lists all seven faces.
VolumeMeshResult two_tetrahedra(bool boundaries, bool box_face) {
  VolumeMeshResult r;
  r.mesh.nodes = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}};
  r.mesh.tets = {{0, 1, 2, 3}, {1, 2, 3, 4}};
  r.mesh.tet_organ = {2, 1};
  if (!boundaries) return r;
  r.facets.push_back({{1, 2, 3}, 1, 2, false});
  for (const auto& f : std::vector<std::array<int, 3>>{{0, 1, 2}, {0, 1, 3}, {0, 2, 3}})
    r.facets.push_back({f, 2, 0, box_face && f == std::array<int, 3>{0, 1, 2}});
  for (const auto& f : std::vector<std::array<int, 3>>{{1, 2, 4}, {1, 3, 4}, {2, 3, 4}})
    r.facets.push_back({f, 1, 0, false});
  return r;
}

std::vector<SliverReport> first_tetrahedron() {
  SliverReport s;
  s.tet = 0;
  s.organ_id = 2;
  s.organ = "prostate";
  return {s};
}

TEST(SliverPlaces, AnIslandAtAJunctionOnTheImagesBox) {
  auto slivers = first_tetrahedron();
  describe_sliver_places(slivers, two_tetrahedra(true, true));
  const SliverReport& s = slivers[0];
  EXPECT_EQ(s.boundary_faces, 4);
  EXPECT_EQ(s.boundary_vertices, 4);
  // Vertices 1-3: prostate, organ 1 and the outside.
  EXPECT_EQ(s.materials_at_vertices, 3);
  EXPECT_TRUE(s.on_image_box);
  EXPECT_EQ(s.place, "a one-tetrahedron island of prostate (all 4 faces on its boundary), at a "
                     "junction of 3 materials, on the image's box");
}

TEST(SliverPlaces, WithoutBoundaryFacesItIsInsideItsOrgan) {
  auto slivers = first_tetrahedron();
  describe_sliver_places(slivers, two_tetrahedra(false, false));
  const SliverReport& s = slivers[0];
  EXPECT_EQ(s.boundary_faces, 0);
  EXPECT_EQ(s.boundary_vertices, 0);
  EXPECT_EQ(s.materials_at_vertices, 2);  // organs 2 and 1 around vertices 1-3, no outside
  EXPECT_FALSE(s.on_image_box);
  EXPECT_EQ(s.place, "inside prostate");
}

TEST(SliverPlaces, OneBoundaryFaceIsAtTheOrgansBoundary) {
  auto slivers = first_tetrahedron();
  VolumeMeshResult r = two_tetrahedra(false, false);
  r.facets.push_back({{1, 2, 3}, 1, 2, false});
  describe_sliver_places(slivers, r);
  EXPECT_EQ(slivers[0].place, "at the prostate boundary (3 of 4 vertices and 1 of 4 faces on organ boundaries)");
}

}  // namespace
}  // namespace prostasim::meshing::detail
