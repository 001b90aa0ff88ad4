// Markers embedded by barycentric coordinates: exact for linear fields, found by the bucket grid
// as by brute force, projected within tolerance, refused (naming the marker) beyond it.
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "prostasim/contact/marker_embedding.hpp"
#include "prostasim/meshing/box_mesh.hpp"
#include "prostasim/pipeline/errors.hpp"

using namespace prostasim;
using namespace prostasim::contact;

namespace {
meshing::TetMesh jittered_box() {
  meshing::BoxMeshOptions o;
  o.size_mm = {20, 15, 10};
  o.nx = 6;
  o.ny = 5;
  o.nz = 4;
  o.jitter = 0.2;
  o.seed = 3;
  return meshing::make_box_tet_mesh(o);
}
}  // namespace

TEST(MarkerEmbedding, InterpolatesLinearFieldsExactly) {
  const meshing::TetMesh mesh = jittered_box();
  const TetLocator locator(mesh);
  // u(x) = A x + b is reproduced exactly by P1 interpolation.
  Eigen::Matrix3d A;
  A << 0.1, -0.2, 0.05, 0.3, 0.01, -0.1, 0.02, 0.04, 0.2;
  const Eigen::Vector3d b(0.5, -1, 2);
  Eigen::VectorXd u(3 * mesh.nodes.size());
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n) u.segment<3>(3 * n) = A * mesh.nodes[n] + b;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ux(0.01, 19.99), uy(0.01, 14.99), uz(0.01, 9.99);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d x(ux(rng), uy(rng), uz(rng));
    const auto p = locator.locate(x, 0.0);
    ASSERT_TRUE(p.has_value());
    EXPECT_EQ(p->projection_distance_mm, 0.0);
    EXPECT_NEAR((p->interpolate(u) - (A * x + b)).norm(), 0.0, 1e-11);
    double sum = 0;
    for (double w : p->weights) {
      EXPECT_GE(w, -1e-10);
      sum += w;
    }
    EXPECT_NEAR(sum, 1.0, 1e-12);
    // The containing element agrees with a brute-force search.
    bool inside = false;
    const auto& t = mesh.tets[p->tet];
    const auto w = barycentric_coordinates({mesh.nodes[t[0]], mesh.nodes[t[1]], mesh.nodes[t[2]], mesh.nodes[t[3]]}, x);
    inside = *std::min_element(w.begin(), w.end()) >= -1e-10;
    EXPECT_TRUE(inside);
  }
}

TEST(MarkerEmbedding, ProjectsWithinToleranceAndNamesMarkersBeyond) {
  const meshing::TetMesh mesh = jittered_box();
  std::vector<MarkerDefinition> markers = {{1, {10, 7, 5}}, {6, {10, 7, 10.4}}};  // 0.4 mm above the top
  const auto embedded = embed_markers(mesh, markers, 1.0, "m.csv");
  EXPECT_EQ(embedded[0].point.projection_distance_mm, 0.0);
  EXPECT_NEAR(embedded[1].point.projection_distance_mm, 0.4, 1e-9);
  EXPECT_NEAR(embedded[1].point.embedded_position_mm.z(), 10.0, 1e-9);
  markers.push_back({8, {10, 7, 14}});
  try {
    embed_markers(mesh, markers, 1.0, "m.csv");
    FAIL() << "marker outside accepted";
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("marker 8"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("4.000 mm"), std::string::npos) << e.what();
  }
}

TEST(MarkerEmbedding, MarkerFileNeedsItsColumns) {
  const std::string ok = ::testing::TempDir() + "/markers_ok.csv";
  std::ofstream(ok) << "marker,x_mm,y_mm,z_mm\n1,0,0,0\n2,1,2,3\n";
  const auto m = read_marker_definitions(ok);
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[1].id, 2);
  EXPECT_EQ(m[1].position_mm, Eigen::Vector3d(1, 2, 3));
  const std::string missing = ::testing::TempDir() + "/markers_missing.csv";
  std::ofstream(missing) << "marker,x_mm,y_mm\n1,0,0\n";
  try {
    read_marker_definitions(missing);
    FAIL();
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("z_mm"), std::string::npos) << e.what();
  }
  const std::string twice = ::testing::TempDir() + "/markers_twice.csv";
  std::ofstream(twice) << "marker,x_mm,y_mm,z_mm\n1,0,0,0\n1,1,1,1\n";
  EXPECT_THROW(read_marker_definitions(twice), pipeline::InputError);
}
