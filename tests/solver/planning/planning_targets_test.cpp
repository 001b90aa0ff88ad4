// Targets from CSV and Slicer markups: plan.mrk.json written by our writer and read back by our
// reader, the LPS <-> RAS flip on a known point, and malformed inputs (InputError, named).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "prostasim/pipeline/errors.hpp"
#include "prostasim/planning/plan_output.hpp"
#include "prostasim/planning/planning_targets.hpp"

namespace fs = std::filesystem;

namespace prostasim::planning {
namespace {

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("planning_targets_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

void write(const fs::path& path, const std::string& text) { std::ofstream(path) << text; }

std::string error_of(const fs::path& path) {
  try {
    read_planning_targets(path);
  } catch (const pipeline::InputError& e) {
    return e.what();
  }
  return "";
}

nlohmann::json markups_with_point(const std::string& frame, const std::vector<double>& position) {
  return {{"@schema", "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#"},
          {"markups",
           {{{"type", "Fiducial"},
             {"coordinateSystem", frame},
             {"controlPoints", {{{"label", "p1"}, {"position", position}, {"positionStatus", "defined"}}}}}}}};
}

TEST(PlanningTargets, PlanMarkupsRoundTripThroughOurWriterAndReader) {
  PlanResult a, b;
  a.target = {"apex", {1.25, -2.5, 3.75}};
  b.target = {"base left", {-10.0, 20.0, -30.5}};
  for (PlanResult* r : {&a, &b}) {
    r->outcome.tip_mm = r->target.position_ras_mm + Eigen::Vector3d(0.1, 0.2, 0.3);
    r->outcome.target_mm = r->target.position_ras_mm + Eigen::Vector3d(0.01, 0.0, 0.0);
    r->outcome.path_mm = {Eigen::Vector3d(0, -10, 0), r->outcome.tip_mm};
  }
  const fs::path path = scratch("plan.mrk.json");
  segmentation::write_slicer_markups(path, plan_markups({a, b}));
  // Our writer writes LPS: x and y negated in the file.
  const nlohmann::json raw = nlohmann::json::parse(std::ifstream(path));
  ASSERT_EQ(raw["markups"][0]["coordinateSystem"], "LPS");
  EXPECT_DOUBLE_EQ(raw["markups"][0]["controlPoints"][0]["position"][0].get<double>(), -1.25);
  EXPECT_DOUBLE_EQ(raw["markups"][0]["controlPoints"][0]["position"][1].get<double>(), 2.5);
  EXPECT_DOUBLE_EQ(raw["markups"][0]["controlPoints"][0]["position"][2].get<double>(), 3.75);
  // Our reader takes the "targets" list only, back in RAS.
  const std::vector<PlanningTarget> back = read_planning_targets(path);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].name, "apex");
  EXPECT_EQ(back[1].name, "base left");
  EXPECT_LT((back[0].position_ras_mm - a.target.position_ras_mm).norm(), 1e-9);
  EXPECT_LT((back[1].position_ras_mm - b.target.position_ras_mm).norm(), 1e-9);
}

TEST(PlanningTargets, LpsAndRasMarkupsGiveTheSameWorldPoint) {
  write(scratch("lps.mrk.json"), markups_with_point("LPS", {10.0, -20.0, 30.0}).dump());
  write(scratch("ras.mrk.json"), markups_with_point("RAS", {-10.0, 20.0, 30.0}).dump());
  const auto lps = read_planning_targets(scratch("lps.mrk.json"));
  const auto ras = read_planning_targets(scratch("ras.mrk.json"));
  ASSERT_EQ(lps.size(), 1u);
  ASSERT_EQ(ras.size(), 1u);
  EXPECT_EQ(lps[0].position_ras_mm, Eigen::Vector3d(-10.0, 20.0, 30.0));
  EXPECT_EQ(ras[0].position_ras_mm, Eigen::Vector3d(-10.0, 20.0, 30.0));
  EXPECT_EQ(lps[0].name, "p1");
}

TEST(PlanningTargets, CsvTargets) {
  write(scratch("t.csv"), "target,x_mm,y_mm,z_mm\nA,1,2,3\nB,-4.5,5,6\n");
  const auto t = read_planning_targets(scratch("t.csv"));
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[1].name, "B");
  EXPECT_EQ(t[1].position_ras_mm, Eigen::Vector3d(-4.5, 5.0, 6.0));
}

TEST(PlanningTargets, BadFilesAreInputErrorsNamingTheProblem) {
  write(scratch("empty.csv"), "target,x_mm,y_mm,z_mm\n");
  EXPECT_NE(error_of(scratch("empty.csv")).find("empty"), std::string::npos) << error_of(scratch("empty.csv"));
  write(scratch("columns.csv"), "name,x,y,z\nA,1,2,3\n");
  EXPECT_NE(error_of(scratch("columns.csv")).find("target"), std::string::npos);
  write(scratch("twice.csv"), "target,x_mm,y_mm,z_mm\nA,1,2,3\nA,1,2,4\n");
  EXPECT_NE(error_of(scratch("twice.csv")).find("twice"), std::string::npos);
  write(scratch("broken.mrk.json"), "{\"markups\": [ {\"type\": \"Fiducial\", ");
  EXPECT_NE(error_of(scratch("broken.mrk.json")).find("broken.mrk.json"), std::string::npos);
  write(scratch("frame.mrk.json"), markups_with_point("XYZ", {1.0, 2.0, 3.0}).dump());
  EXPECT_NE(error_of(scratch("frame.mrk.json")).find("coordinateSystem"), std::string::npos)
      << error_of(scratch("frame.mrk.json"));
  nlohmann::json none = markups_with_point("RAS", {1.0, 2.0, 3.0});
  none["markups"][0]["controlPoints"] = nlohmann::json::array();
  write(scratch("none.mrk.json"), none.dump());
  EXPECT_NE(error_of(scratch("none.mrk.json")).find("no targets"), std::string::npos) << error_of(scratch("none.mrk.json"));
  write(scratch("position.mrk.json"), markups_with_point("RAS", {1.0, 2.0}).dump());
  EXPECT_FALSE(error_of(scratch("position.mrk.json")).empty());
}

TEST(PlanningTargets, PolylineVtuListsThePointsInOrder) {
  const fs::path path = scratch("path.vtu");
  write_polyline_vtu(path, {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(2, 4, 6.5)});
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("NumberOfPoints=\"3\" NumberOfCells=\"1\""), std::string::npos);
  EXPECT_NE(text.find("2 4 6.5"), std::string::npos);
  EXPECT_NE(text.find(" 0 1 2\n"), std::string::npos);
}

}  // namespace
}  // namespace prostasim::planning
