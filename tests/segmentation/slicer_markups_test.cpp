// 3D Slicer markups (.mrk.json): the LPS/RAS flip on a known point, round trips, the fields
// Slicer needs (validated by Python's jsonschema against tests/segmentation/
// slicer_markups_required.schema.json), files in Slicer's own style, refusals.
#include <gtest/gtest.h>

#include <memory>

#include "peer_support.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/slicer_markups.hpp"
#include "error_message.hpp"
#include "test_paths.hpp"

namespace prostasim::segmentation {
namespace {
namespace fs = std::filesystem;
using testing::quoted;
using Json = nlohmann::json;

using testing::input_error_message;

// jsonschema (Debian python3-jsonschema) as the independent validator; returns "" when valid.
std::string schema_violations(const fs::path& file) {
  const fs::path schema = prostasim::testing::source_dir() / "tests/segmentation/slicer_markups_required.schema.json";
  const std::string script =
      "import json, sys, jsonschema\n"
      "schema = json.load(open(sys.argv[1]))\n"
      "errors = [e.message for e in jsonschema.Draft7Validator(schema).iter_errors(json.load(open(sys.argv[2])))]\n"
      "print('; '.join(errors))\n";
  const fs::path script_path = file.parent_path() / "validate_markups.py";
  pipeline::write_text_atomic(script_path, script);
  std::string out = testing::run_command(std::string(testing::system_python()) + " " + quoted(script_path) +
                                         " " + quoted(schema) + " " + quoted(file));
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

class SlicerMarkups : public ::testing::Test {
 protected:
  void SetUp() override { scratch_ = std::make_unique<testing::ScratchDir>("slicer_markups"); }
  fs::path path(const std::string& name) const { return scratch_->path() / name; }
  std::unique_ptr<testing::ScratchDir> scratch_;
};

TEST_F(SlicerMarkups, AKnownRasPointIsWrittenAsLpsWithXAndYNegated) {
  const Eigen::Vector3d ras(12.5, -31.25, 47.0);  // 12.5 mm right, 31.25 mm posterior
  segmentation::write_slicer_markups(path("one.mrk.json"), {segmentation::point_list("markers", {"M1"}, {ras})});
  const Json file = pipeline::read_json_file(path("one.mrk.json"));
  const Json& markup = file["markups"][0];
  EXPECT_EQ(markup["coordinateSystem"], "LPS");
  EXPECT_EQ(markup["type"], "Fiducial");
  const Json& position = markup["controlPoints"][0]["position"];
  EXPECT_EQ(position[0].get<double>(), -12.5);   // L = -R
  EXPECT_EQ(position[1].get<double>(), 31.25);   // P = -A
  EXPECT_EQ(position[2].get<double>(), 47.0);    // S unchanged
  EXPECT_EQ(segmentation::lps_from_ras(ras), Eigen::Vector3d(-12.5, 31.25, 47.0));
  EXPECT_EQ(segmentation::lps_from_ras(segmentation::lps_from_ras(ras)), ras);
  // The same point written in RAS carries its coordinates as they are.
  segmentation::write_slicer_markups(path("ras.mrk.json"), {segmentation::point_list("markers", {"M1"}, {ras})}, segmentation::MarkupsFrame::ras);
  const Json ras_file = pipeline::read_json_file(path("ras.mrk.json"));
  EXPECT_EQ(ras_file["markups"][0]["coordinateSystem"], "RAS");
  EXPECT_EQ(ras_file["markups"][0]["controlPoints"][0]["position"][0].get<double>(), 12.5);
  // Both read back to the RAS point.
  EXPECT_EQ(segmentation::read_slicer_markups(path("one.mrk.json"))[0].points[0].position_ras_mm, ras);
  EXPECT_EQ(segmentation::read_slicer_markups(path("ras.mrk.json"))[0].points[0].position_ras_mm, ras);
}

TEST_F(SlicerMarkups, MarkersTrajectoryAndGuideRoundTripExactly) {
  std::vector<Eigen::Vector3d> markers = {{0.0, 20.129397328621017, -7.461180801413695},
                                          {18.364432594047972, 8.672886518809594, -12.0},
                                          {-1e-7, 1.0 / 3.0, 123456.789}};
  std::vector<Eigen::Vector3d> tip;
  for (int i = 0; i <= 60; ++i) tip.emplace_back(0.1 * i * i / 60.0, -23.0 + 0.01 * i, -12.0 + i);
  std::vector<segmentation::Markup> written = {segmentation::point_list("markers", {"1", "2", "3"}, markers),
                                 segmentation::open_curve("needle_tip", tip),
                                 segmentation::line_segment("guide", {0, -23, -12}, {0, -23, 28})};
  written[0].points.push_back({"unplaced", "no position yet", Eigen::Vector3d::Zero(), false});
  for (const segmentation::MarkupsFrame frame : {segmentation::MarkupsFrame::lps, segmentation::MarkupsFrame::ras}) {
    const fs::path file = path(frame == segmentation::MarkupsFrame::lps ? "all_lps.mrk.json" : "all_ras.mrk.json");
    segmentation::write_slicer_markups(file, written, frame);
    EXPECT_EQ(schema_violations(file), "");
    const std::vector<segmentation::Markup> read = segmentation::read_slicer_markups(file);
    ASSERT_EQ(read.size(), written.size());
    for (std::size_t m = 0; m < read.size(); ++m) {
      EXPECT_EQ(read[m].type, written[m].type);
      EXPECT_EQ(read[m].name, written[m].name);
      EXPECT_EQ(read[m].color, written[m].color);
      ASSERT_EQ(read[m].points.size(), written[m].points.size());
      for (std::size_t p = 0; p < read[m].points.size(); ++p) {
        EXPECT_EQ(read[m].points[p].label, written[m].points[p].label);
        EXPECT_EQ(read[m].points[p].defined, written[m].points[p].defined);
        if (written[m].points[p].defined) {
          EXPECT_EQ(read[m].points[p].position_ras_mm, written[m].points[p].position_ras_mm)
              << "markup " << m << " point " << p;  // bit for bit: JSON keeps 17 digits
        }
      }
    }
  }
  // Same input, same bytes.
  segmentation::write_slicer_markups(path("again.mrk.json"), written);
  EXPECT_EQ(pipeline::read_text_file(path("again.mrk.json")), pipeline::read_text_file(path("all_lps.mrk.json")));
}

TEST_F(SlicerMarkups, TheRequiredFieldsCheckCanFail) {
  // The validator is not a rubber stamp: a file missing coordinateSystem and a short position fails.
  pipeline::write_text_atomic(path("broken.mrk.json"),
                    std::string("{\"@schema\": \"") + segmentation::kMarkupsSchemaUrl +
                        "\", \"markups\": [{\"type\": \"Fiducial\", \"controlPoints\": "
                        "[{\"position\": [1, 2]}]}]}");
  const std::string violations = schema_violations(path("broken.mrk.json"));
  EXPECT_NE(violations.find("coordinateSystem"), std::string::npos) << violations;
  EXPECT_NE(violations.find("[1, 2]"), std::string::npos) << violations;
}

TEST_F(SlicerMarkups, FilesInSlicersStyleRead) {
  // As Slicer 5 writes a point list (LPS, orientation, display block), plus a RAS line in um.
  pipeline::write_text_atomic(path("slicer.mrk.json"), R"({
    "@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#",
    "markups": [
        {"type": "Fiducial", "coordinateSystem": "LPS", "coordinateUnits": "mm", "locked": false,
         "fixedNumberOfControlPoints": false, "labelFormat": "%N-%d", "lastUsedControlPointNumber": 2,
         "controlPoints": [
            {"id": "1", "label": "F-1", "description": "", "associatedNodeID": "vtkMRMLScalarVolumeNode1",
             "position": [-4.0, 21.5, -8.25], "orientation": [-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0],
             "selected": true, "locked": false, "visibility": true, "positionStatus": "defined"},
            {"id": "2", "label": "F-2", "position": [0.0, 0.0, 0.0], "positionStatus": "undefined"}],
         "measurements": [], "display": {"visibility": true, "color": [0.4, 1.0, 1.0]}},
        {"type": "Line", "name": "entry", "coordinateSystem": "RAS", "coordinateUnits": ["um", "UCUM", "micrometer"],
         "controlPoints": [{"position": [1000.0, -23000.0, -12000.0]}, {"position": [1000.0, -23000.0, 28000.0]}]}
    ]})");
  const std::vector<segmentation::Markup> markups = segmentation::read_slicer_markups(path("slicer.mrk.json"));
  ASSERT_EQ(markups.size(), 2u);
  EXPECT_EQ(markups[0].points[0].position_ras_mm, Eigen::Vector3d(4.0, -21.5, -8.25));
  EXPECT_FALSE(markups[0].points[1].defined);
  EXPECT_FALSE(markups[0].locked);
  EXPECT_EQ(markups[1].type, segmentation::MarkupType::line);
  EXPECT_TRUE(markups[1].points[0].position_ras_mm.isApprox(Eigen::Vector3d(1.0, -23.0, -12.0), 1e-12));
  const segmentation::EntryAndDirection pose = segmentation::read_entry_and_direction(path("slicer.mrk.json"));
  EXPECT_TRUE(pose.entry_ras_mm.isApprox(Eigen::Vector3d(1.0, -23.0, -12.0), 1e-12));
  EXPECT_TRUE(pose.direction.isApprox(Eigen::Vector3d::UnitZ(), 1e-12));
  EXPECT_NE(pose.source.find("entry"), std::string::npos);
}

TEST_F(SlicerMarkups, TwoPointListsGiveAnEntryAndDirectionOthersAreRefused) {
  segmentation::write_slicer_markups(path("two.mrk.json"), {segmentation::point_list("pose", {"entry", "toward"}, {{0, 0, 0}, {0, 3, 4}})});
  const segmentation::EntryAndDirection pose = segmentation::read_entry_and_direction(path("two.mrk.json"));
  EXPECT_TRUE(pose.direction.isApprox(Eigen::Vector3d(0, 0.6, 0.8), 1e-15));
  segmentation::write_slicer_markups(path("three.mrk.json"), {segmentation::point_list("pose", {"a", "b", "c"}, {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}})});
  std::string message = input_error_message([&] { segmentation::read_entry_and_direction(path("three.mrk.json")); });
  EXPECT_NE(message.find("three.mrk.json"), std::string::npos) << message;
  EXPECT_NE(message.find("Line"), std::string::npos) << message;
  segmentation::write_slicer_markups(path("same.mrk.json"), {segmentation::line_segment("guide", {1, 2, 3}, {1, 2, 3})});
  message = input_error_message([&] { segmentation::read_entry_and_direction(path("same.mrk.json")); });
  EXPECT_NE(message.find("coincide"), std::string::npos) << message;
}

TEST_F(SlicerMarkups, MalformedFilesAreRefusedNamingFileMarkupAndField) {
  const std::string schema = std::string("\"@schema\": \"") + segmentation::kMarkupsSchemaUrl + "\"";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"{not json", "not valid JSON"},
      {"[1, 2]", "not a JSON object"},
      {"{\"markups\": []}", "@schema"},
      {"{\"@schema\": \"https://example.org/other.json\", \"markups\": []}", "not a 3D Slicer markups schema"},
      {"{" + schema + "}", "\"markups\" array"},
      {"{" + schema + ", \"markups\": [{\"name\": \"m\"}]}", "markup 0 (\"m\"): no \"type\""},
      {"{" + schema + ", \"markups\": [{\"type\": \"Polygon\"}]}", "type \"Polygon\""},
      {"{" + schema + ", \"markups\": [{\"type\": \"Fiducial\", \"coordinateSystem\": \"LAS\"}]}", "coordinateSystem \"LAS\""},
      {"{" + schema + ", \"markups\": [{\"type\": \"Fiducial\", \"coordinateUnits\": \"cm\"}]}", "coordinateUnits"},
      {"{" + schema + ", \"markups\": [{\"type\": \"Fiducial\", \"controlPoints\": [{\"position\": [1, 2]}]}]}",
       "markup 0 control point 0: \"position\" must be three numbers"},
      {"{" + schema + ", \"markups\": [{\"type\": \"Fiducial\", \"controlPoints\": [{\"label\": \"x\"}]}]}", "no \"position\""},
      {"{" + schema + ", \"markups\": [{\"type\": \"Fiducial\", \"controlPoints\": [{\"position\": [1, \"2\", 3]}]}]}", "finite numbers"},
      {"{" + schema + ", \"markups\": [{\"type\": \"Fiducial\", \"controlPoints\": {}}]}", "not an array"},
      {"{" + schema + ", \"markups\": [{\"type\": 3}]}", "\"type\" must be a string"},
  };
  for (std::size_t c = 0; c < cases.size(); ++c) {
    SCOPED_TRACE(cases[c].first);
    const fs::path file = path("bad" + std::to_string(c) + ".mrk.json");
    pipeline::write_text_atomic(file, cases[c].first);
    const std::string message = input_error_message([&] { segmentation::read_slicer_markups(file); });
    EXPECT_NE(message.find(file.string()), std::string::npos) << message;
    EXPECT_NE(message.find(cases[c].second), std::string::npos) << message;
  }
  EXPECT_NE(input_error_message([&] { segmentation::read_slicer_markups(path("missing.mrk.json")); }).find("missing.mrk.json"),
            std::string::npos);
  EXPECT_THROW(segmentation::write_slicer_markups(path("empty.mrk.json"), {}), pipeline::UsageError);
}

}  // namespace
}  // namespace prostasim::segmentation
