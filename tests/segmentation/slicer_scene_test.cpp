// The 3D Slicer scene writer: well-formed XML (checked by Python's xml.etree,
// tests/segmentation/mrml_peer.py), every file it names exists beside it, every node reference
// resolves, models in RAS, a case folder gathered as it is laid out.
#include <gtest/gtest.h>

#include <memory>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "peer_support.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/nifti_io.hpp"
#include "prostasim/segmentation/slicer_scene.hpp"
#include "test_paths.hpp"

namespace prostasim::segmentation {
namespace {
namespace fs = std::filesystem;
using testing::quoted;
using Json = nlohmann::json;

Json check_scene(const fs::path& scene) {
  return Json::parse(testing::run_command(
      std::string(testing::system_python()) + " " +
      quoted(prostasim::testing::source_dir() / "tests/segmentation/mrml_peer.py") + " " + quoted(scene)));
}

std::vector<Json> nodes_with_tag(const Json& summary, const std::string& tag) {
  std::vector<Json> out;
  for (const Json& node : summary["nodes"])
    if (node["tag"] == tag) out.push_back(node);
  return out;
}

class SlicerSceneTest : public ::testing::Test {
 protected:
  void SetUp() override {
    scratch_ = std::make_unique<testing::ScratchDir>("slicer_scene");
    case_ = scratch_->path() / "case";
    // A small case laid out as the stages write it.
    segmentation::LabelImage labels;
    labels.geometry.dims = {4, 3, 2};
    labels.voxels = {1, 1, 2, 2, 1, 1, 2, 2, 1, 4, 4, 1, 1, 1, 2, 2, 1, 1, 2, 2, 1, 4, 4, 1};
    segmentation::write_label_image(case_ / "segment/labels_clean.nii.gz", labels);
    pipeline::write_text_atomic(case_ / "segment/organs.csv", "id,organ,kind\n1,adipose,soft\n2,prostate,soft\n4,rectal_wall,soft\n");
    pipeline::write_text_atomic(case_ / "surfaces/prostate.stl", "solid prostate\nendsolid prostate\n");
    pipeline::write_text_atomic(case_ / "surfaces/adipose.stl", "solid adipose\nendsolid adipose\n");
    pipeline::write_text_atomic(case_ / "surfaces/rectal_wall.ply", "ply\nformat ascii 1.0\nend_header\n");
    pipeline::write_text_atomic(case_ / "mesh/mesh.vtu", "<VTKFile/>\n");
    for (int f = 0; f <= 40; ++f)
      pipeline::write_text_atomic(case_ / fmt::format("results/indentation/fields/fields_{:04d}.vtu", f), "<VTKFile/>\n");
    segmentation::write_slicer_markups(case_ / "results/indentation/markers.mrk.json",
                         {segmentation::point_list("markers", {"1", "2"}, {{0, 20, -7}, {18, 8, -12}})});
    segmentation::write_slicer_markups(case_ / "results/insertion/needle tip.mrk.json",
                         {segmentation::open_curve("needle_tip", {{0, -23, -12}, {0, -23, 0}, {1, -22, 20}})});
  }
  std::unique_ptr<testing::ScratchDir> scratch_;
  fs::path case_;
};

TEST_F(SlicerSceneTest, ACaseSceneIsWellFormedAndReferencesItsExistingFiles) {
  const segmentation::OrganTable organs = segmentation::OrganTable::read_csv(prostasim::testing::source_dir() / "data/organs.csv");
  const segmentation::SlicerScene scene = segmentation::case_scene(case_, organs, 5);
  segmentation::write_slicer_scene(case_ / "scene.mrml", scene);
  const Json summary = check_scene(case_ / "scene.mrml");  // exits non-zero on any broken reference

  // The label map with its organ colour table.
  ASSERT_EQ(nodes_with_tag(summary, "LabelMapVolume").size(), 1u);
  const std::vector<Json> volume_storage = nodes_with_tag(summary, "VolumeArchetypeStorage");
  ASSERT_EQ(volume_storage.size(), 1u);
  EXPECT_EQ(volume_storage[0]["file"], "segment/labels_clean.nii.gz");
  const std::string table = pipeline::read_text_file(case_ / "scene_labels.ctbl");
  EXPECT_NE(table.find("\n2 prostate 222 130 102 255\n"), std::string::npos) << table;
  EXPECT_NE(table.find("\n4 rectal_wall "), std::string::npos) << table;
  EXPECT_EQ(table.find("bladder"), std::string::npos) << "only the organs present";

  // Surfaces of the organs present (STL, or PLY when that is what exists), the mesh, 5 frames.
  std::vector<std::string> model_files;
  for (const Json& storage : nodes_with_tag(summary, "ModelStorage")) {
    model_files.push_back(storage["file"]);
    EXPECT_EQ(storage["coordinateSystem"], "RAS");
  }
  const std::vector<std::string> expected_models = {
      "surfaces/adipose.stl", "surfaces/prostate.stl", "surfaces/rectal_wall.ply", "mesh/mesh.vtu",
      "results/indentation/fields/fields_0000.vtu", "results/indentation/fields/fields_0010.vtu",
      "results/indentation/fields/fields_0020.vtu", "results/indentation/fields/fields_0030.vtu",
      "results/indentation/fields/fields_0040.vtu"};
  EXPECT_EQ(model_files, expected_models);
  // Only the last frame of the series is shown; the mesh is hidden.
  std::vector<std::string> shown;
  for (const Json& display : nodes_with_tag(summary, "ModelDisplay"))
    if (display["visibility"] == "true") shown.push_back(display["name"]);
  EXPECT_EQ(shown, (std::vector<std::string>{"adipose display", "prostate display", "rectal_wall display",
                                             "indentation fields_0040 display"}));

  // Both markups files, each node typed by its markup; the space in the name survives encoding.
  const std::vector<Json> markups_storage = nodes_with_tag(summary, "MarkupsJsonStorage");
  ASSERT_EQ(markups_storage.size(), 2u);
  EXPECT_EQ(markups_storage[0]["file"], "results/indentation/markers.mrk.json");
  EXPECT_EQ(markups_storage[1]["file"], "results/insertion/needle tip.mrk.json");
  EXPECT_EQ(nodes_with_tag(summary, "MarkupsFiducial").size(), 1u);
  EXPECT_EQ(nodes_with_tag(summary, "MarkupsCurve").size(), 1u);
  EXPECT_NE(pipeline::read_text_file(case_ / "scene.mrml").find("needle%20tip.mrk.json"), std::string::npos);

  // Same case, same bytes.
  const std::string first = pipeline::read_text_file(case_ / "scene.mrml");
  segmentation::write_slicer_scene(case_ / "scene.mrml", segmentation::case_scene(case_, organs, 5));
  EXPECT_EQ(pipeline::read_text_file(case_ / "scene.mrml"), first);
}

TEST_F(SlicerSceneTest, NamesWithXmlCharactersAndScenesInSubfoldersStayValid) {
  segmentation::SlicerScene scene;
  scene.models.push_back({"a & b <\"c\"> 'd'", case_ / "surfaces/prostate.stl", {1, 0, 0}, 0.5, true});
  scene.markups.push_back({"guide & pose", case_ / "results/indentation/markers.mrk.json", segmentation::MarkupType::line});
  segmentation::write_slicer_scene(case_ / "slicer/deep/scene.mrml", scene);
  const Json summary = check_scene(case_ / "slicer/deep/scene.mrml");
  EXPECT_EQ(nodes_with_tag(summary, "Model")[0]["name"], "a & b <\"c\"> 'd'");
  EXPECT_EQ(nodes_with_tag(summary, "ModelStorage")[0]["file"], "../../surfaces/prostate.stl");
  EXPECT_EQ(nodes_with_tag(summary, "MarkupsLine")[0]["name"], "guide & pose");
  EXPECT_FALSE(fs::exists(case_ / "slicer/deep/scene_labels.ctbl")) << "no label map, no colour table";
}

TEST_F(SlicerSceneTest, TheCheckerRejectsBrokenScenes) {
  // The peer is not a rubber stamp: a dangling reference and a missing file both fail it.
  pipeline::write_text_atomic(case_ / "broken.mrml",
                    "<MRML><Model id=\"m1\" displayNodeRef=\"nothing\"></Model>"
                    "<ModelStorage id=\"s1\" fileName=\"surfaces/missing.stl\"></ModelStorage></MRML>");
  EXPECT_THROW(check_scene(case_ / "broken.mrml"), std::runtime_error);
  pipeline::write_text_atomic(case_ / "malformed.mrml", "<MRML><Model id=\"m1\"></MRML>");
  EXPECT_THROW(check_scene(case_ / "malformed.mrml"), std::runtime_error);
}

TEST_F(SlicerSceneTest, AMissingFileIsRefusedNamingIt) {
  segmentation::SlicerScene scene;
  scene.models.push_back({"bladder", case_ / "surfaces/bladder.stl", segmentation::organ_color("bladder"), 1.0, true});
  try {
    segmentation::write_slicer_scene(case_ / "scene.mrml", scene);
    FAIL() << "no exception";
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("surfaces/bladder.stl"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(case_ / "scene.mrml"));
}

}  // namespace
}  // namespace prostasim::segmentation
