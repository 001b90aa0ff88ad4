// Comparison of simulated with measured data, against hand-computed errors.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "prostasim/diagnosis/comparison.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace fs = std::filesystem;
using namespace prostasim;
using namespace prostasim::diagnosis;

namespace {
fs::path write_temp(const std::string& name, const std::string& text) {
  const fs::path path = fs::temp_directory_path() / ("prostasim_comparison_" + name);
  pipeline::write_text_atomic(path, text);
  return path;
}
}  // namespace

TEST(CompareMarkers, FinalDisplacementErrorsAndRmse) {
  const auto simulated = MarkerTracks::read_csv(write_temp("sim.csv",
      "time_s,marker,x_mm,y_mm,z_mm,dx_mm,dy_mm,dz_mm\n"
      "0,1,0,0,0,0,0,0\n10,1,3,4,0,3,4,0\n0,2,10,0,0,0,0,0\n10,2,10,1,0,0,1,0\n"));
  const auto measured = MarkerTracks::read_csv(write_temp("meas.csv",
      "marker,dx_mm,dy_mm,dz_mm\n1,3,4,1\n2,0,1,0\n"));
  const auto comparison = compare_markers(simulated, measured);
  ASSERT_EQ(comparison.markers.size(), 2u);
  EXPECT_NEAR(comparison.markers[0].absolute_error_mm, 1.0, 1e-12);
  EXPECT_NEAR(comparison.markers[1].absolute_error_mm, 0.0, 1e-12);
  EXPECT_NEAR(comparison.rmse_mm, std::sqrt(0.5), 1e-12);
  EXPECT_EQ(comparison.max_error_marker, 1);
  EXPECT_DOUBLE_EQ(comparison.time_s, 10.0);
  EXPECT_TRUE(comparison.markers[1].has_position);
  EXPECT_NEAR(comparison.markers[1].reference_position_mm.x(), 10.0, 1e-12);
}

TEST(CompareMarkers, InterpolatesSimulationAtMeasuredTimes) {
  const auto simulated = MarkerTracks::read_csv(write_temp("sim_t.csv",
      "time_s,marker,dx_mm,dy_mm,dz_mm\n0,1,0,0,0\n2,1,2,0,0\n"));
  const auto measured = MarkerTracks::read_csv(write_temp("meas_t.csv",
      "time_s,marker,dx_mm,dy_mm,dz_mm\n0.5,1,0.5,0,0\n1.0,1,1.5,0,0\n"));
  const auto comparison = compare_markers(simulated, measured);
  ASSERT_EQ(comparison.rmse_over_time.size(), 2u);
  EXPECT_NEAR(comparison.rmse_over_time[0].second, 0.0, 1e-12);
  EXPECT_NEAR(comparison.rmse_over_time[1].second, 0.5, 1e-12);
  EXPECT_NEAR(comparison.rmse_mm, 0.5, 1e-12);
}

TEST(CompareMarkers, MismatchedIdsAndBadFilesAreInputErrors) {
  const auto simulated = MarkerTracks::read_csv(write_temp("a.csv", "marker,dx_mm,dy_mm,dz_mm\n1,0,0,0\n"));
  const auto measured = MarkerTracks::read_csv(write_temp("b.csv", "marker,dx_mm,dy_mm,dz_mm\n2,0,0,0\n"));
  EXPECT_THROW(compare_markers(simulated, measured), pipeline::InputError);
  EXPECT_THROW(MarkerTracks::read_csv(write_temp("c.csv", "marker,dx_mm,dy_mm\n1,0,0\n")), pipeline::InputError);
  EXPECT_THROW(MarkerTracks::read_csv(write_temp("d.csv",
                   "time_s,marker,dx_mm,dy_mm,dz_mm\n1,1,0,0,0\n0.5,1,0,0,0\n")),
               pipeline::InputError);
}

TEST(CompareTips, PeakErrorAndItsDepth) {
  const auto simulated = TipTrajectory::read_csv(write_temp("tip_sim.csv",
      "time_s,depth_mm,x_mm,y_mm,z_mm\n0,0,0,0,0\n10,10,0,0,10\n20,20,0,2,20\n"));
  const auto measured = TipTrajectory::read_csv(write_temp("tip_meas.csv",
      "depth_mm,x_mm,y_mm,z_mm\n5,0,0,5\n15,0,0,15\n20,0,1,20\n"));
  const auto comparison = compare_tips(simulated, measured);
  ASSERT_EQ(comparison.error_mm.size(), 3u);
  EXPECT_NEAR(comparison.error_mm[0], 0.0, 1e-12);
  EXPECT_NEAR(comparison.error_mm[1], 1.0, 1e-12);  // simulated y interpolates to 1 at 15 mm
  EXPECT_NEAR(comparison.error_mm[2], 1.0, 1e-12);
  EXPECT_NEAR(comparison.peak_error_mm, 1.0, 1e-12);
  EXPECT_EQ(comparison.peak_error_depth_mm, 15.0);  // the first depth that reaches the peak
  EXPECT_NEAR(comparison.rmse_mm, std::sqrt(2.0 / 3.0), 1e-12);
  const auto beyond = TipTrajectory::read_csv(write_temp("tip_far.csv", "depth_mm,x_mm,y_mm,z_mm\n25,0,0,25\n"));
  EXPECT_THROW(compare_tips(simulated, beyond), pipeline::InputError);
}

TEST(CompareTips, ApproachRowsAtOneDepthKeepTheEntryPoint) {
  // prostasim-simulate writes depth 0 while the tip crosses the gap to the tissue (a guide that
  // starts away from it): the comparison keeps the entry point, the last row at depth 0.
  const auto simulated = TipTrajectory::read_csv(write_temp("tip_gap.csv",
      "time_s,depth_mm,x_mm,y_mm,z_mm\n0,0,0,-2,0\n1,0,0,-1,0\n2,0,0,0,0\n3,1,0,1,0\n4,2,0,2,0\n"));
  ASSERT_EQ(simulated.depth_mm, (std::vector<double>{0, 1, 2}));
  EXPECT_EQ(simulated.position_mm[0], Eigen::Vector3d(0, 0, 0));
  const auto measured = TipTrajectory::read_csv(write_temp("tip_in.csv", "depth_mm,x_mm,y_mm,z_mm\n0.5,0,0.5,0\n2,0,2,0\n"));
  const auto comparison = compare_tips(simulated, measured);
  EXPECT_NEAR(comparison.rmse_mm, 0.0, 1e-12);
  // Going back out is still refused, naming the row.
  try {
    TipTrajectory::read_csv(write_temp("tip_back.csv", "depth_mm,x_mm,y_mm,z_mm\n0,0,0,0\n2,0,2,0\n1,0,1,0\n"));
    FAIL() << "a decreasing depth was accepted";
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("row 3"), std::string::npos) << e.what();
  }
}
