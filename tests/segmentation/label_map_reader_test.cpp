// The one label-map entry point: format by name and content, the same LabelImage from NIfTI, NRRD
// and Slicer files of one volume, and label tables by value or by segment name.
#include <gtest/gtest.h>

#include <fstream>
#include <memory>

#include <nlohmann/json.hpp>

#include "peer_support.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/label_map_reader.hpp"
#include "prostasim/segmentation/nifti_io.hpp"
#include "error_message.hpp"
#include "test_paths.hpp"

namespace prostasim::segmentation {
namespace {
namespace fs = std::filesystem;
using testing::quoted;
using Json = nlohmann::json;

using testing::input_error_message;

segmentation::OrganTable canonical_organs() {
  return segmentation::OrganTable::read_csv(prostasim::testing::source_dir() / "data/organs.csv");
}

class LabelMapReader : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scratch_ = std::make_unique<testing::ScratchDir>("label_map_reader");
    testing::run_command(std::string(testing::system_python()) + " " +
                         quoted(prostasim::testing::source_dir() / "tests/segmentation/nrrd_peer.py") +
                         " make " + quoted(scratch_->path() / "peer"));
  }
  static void TearDownTestSuite() { scratch_.reset(); }
  static fs::path file(const std::string& name) { return scratch_->path() / "peer" / name; }
  static fs::path write_table(const std::string& name, const std::string& text) {
    const fs::path path = scratch_->path() / name;
    pipeline::write_text_atomic(path, text);
    return path;
  }
  static inline std::unique_ptr<testing::ScratchDir> scratch_;
};

TEST_F(LabelMapReader, FormatComesFromTheNameAndForNrrdFromTheSegmentFields) {
  EXPECT_EQ(segmentation::label_file_format(file("lps_raw.nrrd")), segmentation::LabelFileFormat::nrrd);
  EXPECT_EQ(segmentation::label_file_format(file("detached.nhdr")), segmentation::LabelFileFormat::nrrd);
  EXPECT_EQ(segmentation::label_file_format(file("layered.seg.nrrd")), segmentation::LabelFileFormat::slicer_segmentation);
  EXPECT_EQ(segmentation::label_file_format(file("segmentation_named_plain.nrrd")),
            segmentation::LabelFileFormat::slicer_segmentation);
  // A NRRD without an extension is known by its magic line.
  fs::copy_file(file("lps_raw.nrrd"), scratch_->path() / "no_extension");
  EXPECT_EQ(segmentation::label_file_format(scratch_->path() / "no_extension"), segmentation::LabelFileFormat::nrrd);
  pipeline::write_text_atomic(scratch_->path() / "labels.mha", "ObjectType = Image\n");
  const std::string message = input_error_message([&] { segmentation::label_file_format(scratch_->path() / "labels.mha"); });
  EXPECT_NE(message.find("labels.mha"), std::string::npos) << message;
  EXPECT_NE(message.find(".seg.nrrd"), std::string::npos) << message;
  EXPECT_NE(input_error_message([&] { segmentation::read_label_volume(scratch_->path() / "missing.nii.gz"); })
                .find("not found"),
            std::string::npos);
}

TEST_F(LabelMapReader, OneVolumeReadsTheSameFromNiftiAndNrrd) {
  const segmentation::LabelImage from_nrrd = segmentation::read_label_volume(file("lps_raw.nrrd"));
  const fs::path nifti = scratch_->path() / "same.nii.gz";
  segmentation::write_label_image(nifti, from_nrrd);
  const segmentation::LabelImage from_nifti = segmentation::read_label_volume(nifti);
  EXPECT_EQ(from_nifti.voxels, from_nrrd.voxels);
  // NIfTI-1 keeps the sform in float32.
  EXPECT_TRUE(from_nifti.geometry.voxel_to_world.isApprox(from_nrrd.geometry.voxel_to_world, 1e-6));
  // A Slicer file comes back flattened, segment N as N + 1.
  const segmentation::LabelImage flat = segmentation::read_label_volume(file("layered.seg.nrrd"));
  for (std::int32_t v : flat.voxels) EXPECT_TRUE(v >= 0 && v <= 4) << v;
}

TEST_F(LabelMapReader, SegmentNamesCompareWithoutCaseAndSpacing) {
  EXPECT_EQ(segmentation::normalized_segment_name("  Right   Lung "), "right lung");
  EXPECT_EQ(segmentation::normalized_segment_name("rectal_wall"), "rectal wall");
  EXPECT_EQ(segmentation::normalized_segment_name("Rectal-Wall"), "rectal wall");
  EXPECT_EQ(segmentation::normalized_segment_name("__"), "");
}

TEST_F(LabelMapReader, SegmentTablesMapNamesToTheFlattenedValues) {
  const segmentation::OrganTable organs = canonical_organs();
  // Segments of layered.seg.nrrd: Tissue, "Right  lung", Sphere, Plate (values 1..4).
  const fs::path table = write_table("segments.csv",
                                     "# a comment\nSegment,Organ\ntissue,adipose\nRIGHT LUNG,bladder\n"
                                     "sphere,prostate\nplate,spine\nnot in this file,rectal_wall\n");
  const segmentation::LabelMapping mapping = segmentation::label_mapping_for(file("layered.seg.nrrd"), table, organs, false);
  EXPECT_EQ(mapping.organ_of_label, (std::map<int, std::string>{
                                        {1, "adipose"}, {2, "bladder"}, {3, "prostate"}, {4, "spine"}}));
  // A segment left out of the table: refused with its name and the setting, or left outside.
  const fs::path partial = write_table("partial.csv", "segment,organ\ntissue,adipose\nsphere,prostate\n");
  const std::string message =
      input_error_message([&] { segmentation::label_mapping_for(file("layered.seg.nrrd"), partial, organs, false); });
  EXPECT_NE(message.find("\"Right  lung\""), std::string::npos) << message;
  EXPECT_NE(message.find("\"Plate\""), std::string::npos) << message;
  EXPECT_NE(message.find("ignore_unmapped"), std::string::npos) << message;
  EXPECT_EQ(segmentation::label_mapping_for(file("layered.seg.nrrd"), partial, organs, true).organ_of_label.size(), 2u);
  // A table that names none of the file's segments.
  const fs::path other = write_table("other.csv", "segment,organ\nliver,prostate\n");
  EXPECT_NE(input_error_message([&] { segmentation::label_mapping_for(file("layered.seg.nrrd"), other, organs, true); })
                .find("right table"),
            std::string::npos);
}

TEST_F(LabelMapReader, TablesOfTheWrongKindAreRefusedSayingWhichToWrite) {
  const segmentation::OrganTable organs = canonical_organs();
  const fs::path numeric = write_table("numeric.csv", "label,organ\n1,adipose\n");
  const fs::path by_name = write_table("by_name.csv", "segment,organ\ntissue,adipose\n");
  std::string message =
      input_error_message([&] { segmentation::label_mapping_for(file("layered.seg.nrrd"), numeric, organs, false); });
  EXPECT_NE(message.find("segment,organ"), std::string::npos) << message;
  EXPECT_NE(message.find("\"Sphere\""), std::string::npos) << message;
  message = input_error_message([&] { segmentation::label_mapping_for(file("lps_raw.nrrd"), by_name, organs, false); });
  EXPECT_NE(message.find("label,organ"), std::string::npos) << message;
  EXPECT_EQ(segmentation::label_mapping_for(file("lps_raw.nrrd"), numeric, organs, false).organ_of_label.at(1), "adipose");
  const fs::path neither = write_table("neither.csv", "value,tissue\n1,adipose\n");
  message = input_error_message([&] { segmentation::label_mapping_for(file("lps_raw.nrrd"), neither, organs, false); });
  EXPECT_NE(message.find("neither.csv"), std::string::npos) << message;
  EXPECT_NE(message.find("\"segment,organ\""), std::string::npos) << message;
  const fs::path bad_organ = write_table("bad_organ.csv", "segment,organ\ntissue,Fat Tissue\n");
  message = input_error_message([&] { segmentation::label_mapping_for(file("layered.seg.nrrd"), bad_organ, organs, true); });
  EXPECT_NE(message.find("bad_organ.csv:2"), std::string::npos) << message;
  const fs::path twice = write_table("twice.csv", "segment,organ\ntissue,adipose\nTissue,prostate\n");
  message = input_error_message([&] { segmentation::label_mapping_for(file("layered.seg.nrrd"), twice, organs, true); });
  EXPECT_NE(message.find("appears twice"), std::string::npos) << message;
}

TEST_F(LabelMapReader, WithoutATableSegmentNamesThatAreOrganNamesMapThemselves) {
  const segmentation::OrganTable organs = canonical_organs();
  // No segment of layered.seg.nrrd is an organ: refused, listing both sides.
  std::string message =
      input_error_message([&] { segmentation::label_mapping_for(file("layered.seg.nrrd"), {}, organs, false); });
  EXPECT_NE(message.find("\"Sphere\""), std::string::npos) << message;
  EXPECT_NE(message.find("\"rectal_wall\""), std::string::npos) << message;
  EXPECT_NE(message.find("label_table"), std::string::npos) << message;
  // A file named by organ: "Prostate" and "Rectal wall" map with no table at all.
  std::ifstream in(file("single_layer.seg.nrrd"), std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto rename = [&](const std::string& from, const std::string& to) {
    const auto at = bytes.find(from);
    ASSERT_NE(at, std::string::npos);
    bytes.replace(at, from.size(), to);
  };
  rename("Segment0_Name:=Tissue", "Segment0_Name:=Prostate");
  rename("Segment1_Name:=Right  lung", "Segment1_Name:=Rectal wall");
  const fs::path named = scratch_->path() / "organ_names.seg.nrrd";
  pipeline::write_text_atomic(named, bytes);
  const segmentation::LabelMapping mapping = segmentation::label_mapping_for(named, {}, organs, false);
  EXPECT_EQ(mapping.organ_of_label, (std::map<int, std::string>{{1, "prostate"}, {2, "rectal_wall"}}));
  // Other formats without a table: values are canonical ids, as before.
  EXPECT_EQ(segmentation::label_mapping_for(file("lps_raw.nrrd"), {}, organs, false).organ_of_label.at(4), "rectal_wall");
}

}  // namespace
}  // namespace prostasim::segmentation
