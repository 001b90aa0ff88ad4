// Element quality formulas against closed-form values.
#include <cmath>

#include <gtest/gtest.h>

#include "prostasim/meshing/mesh_quality.hpp"

using namespace prostasim;

namespace {
const Eigen::Vector3d a(1, 1, 1), b(1, -1, -1), c(-1, 1, -1), d(-1, -1, 1);  // regular, edge 2*sqrt(2)
}

TEST(MeshQuality, RegularTetrahedronHasTheClosedFormAngleRatioAndVolume) {
  const double edge = 2 * std::sqrt(2.0);
  EXPECT_NEAR(std::abs(meshing::signed_tet_volume(a, b, c, d)), edge * edge * edge / (6 * std::sqrt(2.0)), 1e-12);
  for (double angle : meshing::dihedral_angles_deg(a, b, c, d))
    EXPECT_NEAR(angle, std::acos(1.0 / 3.0) * 180 / M_PI, 1e-9);  // 70.528...
  EXPECT_NEAR(meshing::radius_ratio(a, b, c, d), 1.0, 1e-12);
}

TEST(MeshQuality, SwappingTwoVerticesFlipsTheSign) {
  EXPECT_NEAR(meshing::signed_tet_volume(a, b, c, d), -meshing::signed_tet_volume(a, c, b, d), 1e-12);
}

TEST(MeshQuality, RightCornerTetrahedronAnglesAndVolume) {
  const Eigen::Vector3d o(0, 0, 0), x(1, 0, 0), y(0, 1, 0), z(0, 0, 1);
  EXPECT_NEAR(meshing::signed_tet_volume(o, x, y, z), 1.0 / 6.0, 1e-15);
  const auto angles = meshing::dihedral_angles_deg(o, x, y, z);
  // Edges at the right corner (01, 02, 03) meet at 90 degrees; the others at acos(1/sqrt(3)).
  for (int e = 0; e < 3; ++e) EXPECT_NEAR(angles[e], 90.0, 1e-9);
  for (int e = 3; e < 6; ++e) EXPECT_NEAR(angles[e], std::acos(1 / std::sqrt(3.0)) * 180 / M_PI, 1e-9);
  // inradius = 1 / (3 + sqrt 3), circumradius = sqrt(3) / 2.
  EXPECT_NEAR(meshing::radius_ratio(o, x, y, z), 3.0 / (3 + std::sqrt(3.0)) / (std::sqrt(3.0) / 2), 1e-12);
}

TEST(MeshQuality, FlatTetrahedronHasRatioZeroAndCountsAsInverted) {
  meshing::TetMesh mesh;
  mesh.nodes = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0, 0, 1}};
  mesh.tets = {{0, 1, 2, 3}, {0, 2, 1, 4}, {0, 1, 2, 4}};
  mesh.tet_organ = {2, 2, 2};
  EXPECT_EQ(meshing::radius_ratio(mesh.nodes[0], mesh.nodes[1], mesh.nodes[2], mesh.nodes[3]), 0.0);
  const meshing::MeshQuality q = meshing::compute_mesh_quality(mesh, {}, {{2, 1.0 / 6.0}});
  EXPECT_EQ(q.inverted, 2);  // the flat one and the negatively oriented one
  ASSERT_EQ(q.organs.size(), 1u);
  EXPECT_NEAR(q.organs[0].volume_mm3, 0.0, 1e-15);  // +1/6 - 1/6 + 0
}

TEST(MeshQuality, LengthStatsOfKnownValues) {
  const meshing::LengthStats s = meshing::length_stats({1, 2, 3, 4});
  EXPECT_EQ(s.count, 4);
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.min, 1);
  EXPECT_DOUBLE_EQ(s.max, 4);
  EXPECT_NEAR(s.stddev, std::sqrt(1.25), 1e-15);
}
