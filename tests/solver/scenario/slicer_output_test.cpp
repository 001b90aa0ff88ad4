// A run's Slicer files (slicer_output.hpp) read back by our markups reader give the run's own
// positions; the file holds them in LPS (x and y of RAS negated) and says so; the scene names
// every file it loads.
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/scenario/guide_pose.hpp"
#include "prostasim/scenario/slicer_output.hpp"
#include "prostasim/segmentation/slicer_markups.hpp"

using namespace prostasim;
using namespace prostasim::scenario;
namespace fs = std::filesystem;

namespace {
ScenarioSettings box_run() {
  ScenarioSettings s;
  s.mode = SimulationMode::condensed;
  s.time_step_s = 0.25;
  s.vtu_every = 2;
  s.guide.pose = GuidePoseSource::anatomy;
  s.guide.radius_mm = 2.5;
  s.guide.length_mm = 30.0;
  s.guide.distance_mm = 1.0;
  return s;
}
}  // namespace

TEST(SlicerOutput, MarkupsRoundTripThroughOurReaderAndAreLps) {
  const fs::path out = fs::path(::testing::TempDir()) / "slicer_output_run";
  fs::remove_all(out);
  const ScenarioModel model = make_lumen_box_model();
  const ScenarioSettings s = box_run();
  SimulationOptions options;
  options.out_dir = out;
  const SimulationResult r =
      run_simulation(model, s, {{1, {20, 22, 15}}, {2, {20, 30, 15}}}, options);
  const auto written = write_run_slicer_files(out, r, s, std::nullopt);
  EXPECT_EQ(written, (std::vector<std::string>{"markers.mrk.json", "guide.mrk.json", "scene.mrml"}));

  const std::vector<segmentation::Markup> markers = segmentation::read_slicer_markups(out / "markers.mrk.json");
  ASSERT_EQ(markers.size(), 2u);
  ASSERT_EQ(markers[1].points.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    const Eigen::Vector3d end = r.markers[i].marker.position_mm + r.marker_displacement_mm.back()[i];
    EXPECT_LT((markers[0].points[i].position_ras_mm - r.markers[i].marker.position_mm).norm(), 1e-9);
    EXPECT_LT((markers[1].points[i].position_ras_mm - end).norm(), 1e-9);
    EXPECT_EQ(markers[1].points[i].label, "marker " + std::to_string(r.markers[i].marker.id));
  }
  EXPECT_GT((markers[1].points[0].position_ras_mm - markers[0].points[0].position_ras_mm).norm(), 1e-3);
  // In the file: LPS, stated, x and y negated.
  const nlohmann::json raw = pipeline::read_json_file(out / "markers.mrk.json");
  EXPECT_EQ(raw["markups"][0]["coordinateSystem"], "LPS");
  const auto p = raw["markups"][0]["controlPoints"][0]["position"];
  EXPECT_DOUBLE_EQ(p[0].get<double>(), -20.0);
  EXPECT_DOUBLE_EQ(p[1].get<double>(), -22.0);
  EXPECT_DOUBLE_EQ(p[2].get<double>(), 15.0);

  const std::vector<segmentation::Markup> guide = segmentation::read_slicer_markups(out / "guide.mrk.json");
  ASSERT_EQ(guide.size(), 2u);
  EXPECT_EQ(guide[0].type, segmentation::MarkupType::line);
  EXPECT_LT((guide[0].points[1].position_ras_mm - r.guide.geometry.tip_mm).norm(), 1e-9);
  EXPECT_LT((guide[0].points[0].position_ras_mm - r.guide.geometry.base_mm()).norm(), 1e-9);

  std::stringstream scene;
  scene << std::ifstream(out / "scene.mrml").rdbuf();
  EXPECT_NE(scene.str().find("markers.mrk.json"), std::string::npos);
  EXPECT_NE(scene.str().find("guide.mrk.json"), std::string::npos);
  EXPECT_NE(scene.str().find("fields_"), std::string::npos);  // the displacement series
}
