// The guide's shape (signed distance against the analytic capsule) and its trajectories.
#include <fstream>

#include <gtest/gtest.h>

#include "prostasim/contact/guide.hpp"
#include "prostasim/pipeline/errors.hpp"

#include "guide_shapes.hpp"

using namespace prostasim;
using namespace prostasim::contact;

using prostasim::testing::unit_guide;

TEST(GuideShape, SignedDistanceOnCylinderAndTip) {
  const GuideGeometry g = unit_guide();
  // Beside the cylinder: radial distance minus radius, normal radial.
  auto d = guide_signed_distance(g, Eigen::Vector3d::Zero(), {5, 0, 3});
  EXPECT_NEAR(d.signed_distance_mm, 3.0, 1e-12);
  EXPECT_NEAR((d.normal - Eigen::Vector3d(1, 0, 0)).norm(), 0.0, 1e-12);
  // Inside: negative.
  d = guide_signed_distance(g, Eigen::Vector3d::Zero(), {0, 1.5, 2});
  EXPECT_NEAR(d.signed_distance_mm, -0.5, 1e-12);
  // Beyond the tip apex on the axis: distance from the apex.
  d = guide_signed_distance(g, Eigen::Vector3d::Zero(), {0, 0, 13});
  EXPECT_NEAR(d.signed_distance_mm, 3.0, 1e-12);
  EXPECT_NEAR((d.normal - Eigen::Vector3d(0, 0, 1)).norm(), 0.0, 1e-12);
  // Off-axis at 45 degrees from the hemisphere centre (0, 0, 8).
  d = guide_signed_distance(g, Eigen::Vector3d::Zero(), Eigen::Vector3d(3, 0, 8 + 3));
  EXPECT_NEAR(d.signed_distance_mm, std::sqrt(18.0) - 2.0, 1e-12);
  // Behind the base the cylinder continues (the guide leaves the body there).
  d = guide_signed_distance(g, Eigen::Vector3d::Zero(), {2.5, 0, -20});
  EXPECT_NEAR(d.signed_distance_mm, 0.5, 1e-12);
  // A translation moves the shape.
  d = guide_signed_distance(g, Eigen::Vector3d(1, 0, 0), {5, 0, 3});
  EXPECT_NEAR(d.signed_distance_mm, 2.0, 1e-12);
}

TEST(GuideShape, GradientMatchesFiniteDifferences) {
  const GuideGeometry g = unit_guide();
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(3, 1, 2), Eigen::Vector3d(1, -2, 9.5), Eigen::Vector3d(-4, 0.3, 12)}) {
    const auto d = guide_signed_distance(g, Eigen::Vector3d::Zero(), p);
    for (int a = 0; a < 3; ++a) {
      Eigen::Vector3d h = Eigen::Vector3d::Zero();
      h[a] = 1e-6;
      const double fd = (guide_signed_distance(g, Eigen::Vector3d::Zero(), p + h).signed_distance_mm -
                         guide_signed_distance(g, Eigen::Vector3d::Zero(), p - h).signed_distance_mm) / 2e-6;
      EXPECT_NEAR(fd, d.normal[a], 1e-6);
    }
  }
}

TEST(GuideShape, BadGeometryIsAnInputError) {
  GuideGeometry g = unit_guide();
  g.radius_mm = 0.0;
  EXPECT_THROW(g.validate("test"), pipeline::InputError);
  g = unit_guide();
  g.axis = Eigen::Vector3d::Zero();
  EXPECT_THROW(g.validate("test"), pipeline::InputError);
}

TEST(GuideTrajectory, RampThenHold) {
  const auto t = GuideTrajectory::ramp(5.0, 0.5);
  EXPECT_DOUBLE_EQ(t.displacement_mm(0.0), 0.0);
  EXPECT_DOUBLE_EQ(t.displacement_mm(4.0), 2.0);
  EXPECT_DOUBLE_EQ(t.displacement_mm(10.0), 5.0);
  EXPECT_DOUBLE_EQ(t.displacement_mm(25.0), 5.0);
  EXPECT_DOUBLE_EQ(t.end_time_s(), 10.0);
}

TEST(GuideTrajectory, FileIsPiecewiseLinearAndValidated) {
  const std::string path = ::testing::TempDir() + "/trajectory_ok.csv";
  std::ofstream(path) << "time_s,displacement_mm\n0,0\n1,1\n3,0.5\n";
  const auto t = GuideTrajectory::read_csv(path);
  EXPECT_DOUBLE_EQ(t.displacement_mm(0.5), 0.5);
  EXPECT_DOUBLE_EQ(t.displacement_mm(2.0), 0.75);
  EXPECT_DOUBLE_EQ(t.displacement_mm(9.0), 0.5);

  const std::string bad = ::testing::TempDir() + "/trajectory_bad.csv";
  std::ofstream(bad) << "time_s,displacement_mm\n0,0\n2,1\n1,2\n";
  try {
    GuideTrajectory::read_csv(bad);
    FAIL() << "non-monotonic time accepted";
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not increasing"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("trajectory_bad.csv"), std::string::npos) << e.what();
  }
  const std::string missing = ::testing::TempDir() + "/trajectory_missing.csv";
  std::ofstream(missing) << "time_s,depth_mm\n0,0\n";
  EXPECT_THROW(GuideTrajectory::read_csv(missing), pipeline::InputError);
}
