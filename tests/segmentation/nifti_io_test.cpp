// NIfTI reader/writer against nibabel (the peer) on files written by nibabel and by other tools.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <memory>
#include <set>

#include <nlohmann/json.hpp>

#include "peer_support.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/nifti_io.hpp"
#include "error_message.hpp"

namespace prostasim::segmentation {
namespace {
namespace fs = std::filesystem;
using testing::nibabel_data_dir;
using testing::quoted;
using testing::run_peer;
using testing::shared_real_dir;
using Json = nlohmann::json;

constexpr double affine_tolerance_mm = 1e-4;

void expect_affine_near(const Eigen::Matrix4d& ours, const Json& theirs, const std::string& what) {
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      EXPECT_NEAR(ours(r, c), theirs[r][c].get<double>(), affine_tolerance_mm)
          << what << " affine entry (" << r << "," << c << ")";
}

Json describe(const std::vector<fs::path>& files) {
  std::string arguments = "describe";
  for (const auto& file : files) arguments += " " + quoted(file);
  return Json::parse(run_peer(arguments));
}

using testing::input_error_message;

class NiftiPeerFiles : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scratch_ = std::make_unique<testing::ScratchDir>("nifti_io");
    run_peer("make " + quoted(scratch_->path() / "peer"));
    std::ifstream in(scratch_->path() / "peer/manifest.json");
    manifest_ = Json::parse(in);
  }
  static void TearDownTestSuite() { scratch_.reset(); }
  static inline std::unique_ptr<testing::ScratchDir> scratch_;
  static inline Json manifest_;
};

TEST_F(NiftiPeerFiles, EveryIntegerDatatypeBothByteOrdersMatchesNibabel) {
  int checked = 0;
  std::set<std::string> dtypes;
  for (const auto& [name, entry] : manifest_.items()) {
    if (entry["kind"] != "label") continue;
    SCOPED_TRACE(name);
    const segmentation::LabelImage image = segmentation::read_label_image(entry["file"].get<std::string>());
    const Json& shape = entry["shape"];
    for (int a = 0; a < 3; ++a) EXPECT_EQ(image.geometry.dims[a], shape[a].get<std::int64_t>());
    if (entry.contains("pixdim_affine")) {
      // No sform/qform: NIfTI method 1 (pixdim scaling, no offset). nibabel instead returns an
      // ANALYZE-style centred, x-flipped affine, so compare with the pixdim matrix it wrote.
      expect_affine_near(image.geometry.voxel_to_world, entry["pixdim_affine"], name);
    } else {
      expect_affine_near(image.geometry.voxel_to_world, entry["affine"], name);
    }
    const std::vector<double> truth = testing::read_raw_doubles(entry["raw"].get<std::string>());
    ASSERT_EQ(truth.size(), image.voxels.size());
    std::int64_t mismatches = 0;
    for (std::size_t v = 0; v < truth.size(); ++v) mismatches += truth[v] != image.voxels[v];
    EXPECT_EQ(mismatches, 0);
    dtypes.insert(entry["dtype"].get<std::string>());
    ++checked;
  }
  EXPECT_GE(checked, 40);
  // nibabel names native little-endian types plainly and big-endian ones with '>'.
  for (const char* dtype : {"int8", "uint8", "int16", ">i2", "uint16", ">u2", "int32", ">i4",
                            "uint32", ">u4", "int64", ">i8", "uint64", ">u8", "float32"}) {
    EXPECT_TRUE(dtypes.count(dtype)) << dtype;
  }
}

TEST_F(NiftiPeerFiles, BrokenAndUnsuitableFilesAreRefusedNamingTheFile) {
  int checked = 0;
  for (const auto& [name, entry] : manifest_.items()) {
    if (entry["kind"] != "refuse") continue;
    SCOPED_TRACE(name);
    const std::string file = entry["file"].get<std::string>();
    const std::string message = input_error_message([&] { segmentation::read_label_image(file); });
    EXPECT_NE(message.find(file), std::string::npos) << message;
    EXPECT_NE(message.find(entry["reason"].get<std::string>()), std::string::npos) << message;
    ++checked;
  }
  EXPECT_GE(checked, 12);
}

TEST_F(NiftiPeerFiles, MemoryCapIsConfigurable) {
  const fs::path file = manifest_["labels_int16_le.nii"]["file"].get<std::string>();
  segmentation::NiftiReadLimits tight;
  tight.max_voxels = 100;  // the file holds 7 x 5 x 4 = 140
  EXPECT_NE(input_error_message([&] { segmentation::read_label_image(file, tight); }).find("memory cap"),
            std::string::npos);
  tight.max_voxels = 140;
  EXPECT_NO_THROW(segmentation::read_label_image(file, tight));
}

TEST(NiftiRead, MissingFileIsAnInputErrorNamingIt) {
  const std::string message =
      input_error_message([] { segmentation::read_label_image("/nonexistent/folder/labels.nii.gz"); });
  EXPECT_NE(message.find("/nonexistent/folder/labels.nii.gz"), std::string::npos) << message;
  EXPECT_NE(message.find("not found"), std::string::npos) << message;
}

TEST(NiftiRead, NibabelDistributionFilesMatchNibabelAffines) {
  const fs::path data = nibabel_data_dir();
  if (!fs::exists(data / "anatomical.nii")) GTEST_SKIP() << "python3-nibabel test data absent";
  const std::vector<fs::path> files = {data / "anatomical.nii", data / "example_nifti2.nii.gz",
                                       data / "example4d.nii.gz", data / "functional.nii",
                                       data / "standard.nii.gz", data / "reoriented_anat_moved.nii"};
  const Json peers = describe(files);
  for (std::size_t f = 0; f < files.size(); ++f) {
    SCOPED_TRACE(files[f].string());
    const segmentation::NiftiHeaderInfo info = segmentation::read_nifti_header(files[f]);
    expect_affine_near(info.geometry.voxel_to_world, peers[f]["affine"], files[f].string());
    EXPECT_EQ(info.version == segmentation::NiftiVersion::nifti2 ? 2 : 1, peers[f]["version"].get<int>());
    for (int a = 0; a < 3; ++a) EXPECT_EQ(info.dims[a], peers[f]["shape"][a].get<std::int64_t>());
  }
}

TEST(NiftiRead, BigEndianAnatomicalVoxelsMatchNibabel) {
  const fs::path file = nibabel_data_dir() / "anatomical.nii";
  if (!fs::exists(file)) GTEST_SKIP() << "python3-nibabel test data absent";
  testing::ScratchDir scratch("anatomical");
  run_peer("dump " + quoted(file) + " " + quoted(scratch.path() / "anatomical.f64"));
  const std::vector<double> truth = testing::read_raw_doubles(scratch.path() / "anatomical.f64");
  const segmentation::LabelImage labels = segmentation::read_label_image(file);  // int16 big-endian, integral
  const segmentation::IntensityImage intensities = segmentation::read_intensity_image(file);
  ASSERT_EQ(truth.size(), labels.voxels.size());
  double max_value = 0;
  for (std::size_t v = 0; v < truth.size(); ++v) {
    ASSERT_EQ(truth[v], labels.voxels[v]) << "voxel " << v;
    ASSERT_EQ(truth[v], intensities.voxels[v]) << "voxel " << v;
    max_value = std::max(max_value, truth[v]);
  }
  EXPECT_GT(max_value, 255.0);  // a swap error would not survive a real image's range
}

TEST(NiftiRead, MultiVolumeNifti2AndCiftiAreRefused) {
  const fs::path data = nibabel_data_dir();
  if (!fs::exists(data / "row_major.dconn.nii")) GTEST_SKIP() << "python3-nibabel test data absent";
  EXPECT_NE(input_error_message([&] { segmentation::read_label_image(data / "example_nifti2.nii.gz"); })
                .find("2 volumes"),
            std::string::npos);
  EXPECT_NE(input_error_message([&] { segmentation::read_label_image(data / "example4d.nii.gz"); })
                .find("2 volumes"),
            std::string::npos);
  const std::string cifti =
      input_error_message([&] { segmentation::read_label_image(data / "row_major.dconn.nii"); });
  EXPECT_NE(cifti.find("CIFTI"), std::string::npos) << cifti;
  EXPECT_NE(cifti.find("row_major.dconn.nii"), std::string::npos) << cifti;
  EXPECT_NE(input_error_message([&] { segmentation::read_nifti_header(data / "row_major.dconn.nii"); })
                .find("CIFTI"),
            std::string::npos);
  // A header whose .img is missing, and ANALYZE 7.5 (no world frame).
  EXPECT_NE(input_error_message([&] { segmentation::read_label_image(data / "nifti1.hdr"); }), "NO EXCEPTION");
  EXPECT_NE(input_error_message([&] { segmentation::read_label_image(data / "analyze.hdr"); }).find("ANALYZE"),
            std::string::npos);
}

TEST(NiftiRead, RealProstateMaskObliqueAffineAndLabels) {
  const fs::path file = shared_real_dir() / "msd_task05_prostate_mask_00.nii";
  if (!fs::exists(file)) GTEST_SKIP() << "shared real data absent: " << file;
  const segmentation::LabelImage image = segmentation::read_label_image(file);
  EXPECT_EQ(image.geometry.dims, (std::array<std::int64_t, 3>{320, 320, 15}));
  const Json peer = describe({file});
  expect_affine_near(image.geometry.voxel_to_world, peer[0]["affine"], "msd");
  // The README's rows, independently of nibabel.
  EXPECT_NEAR(image.geometry.voxel_to_world(1, 2), 1.1561, 1e-4);
  EXPECT_NEAR(image.geometry.voxel_to_world(2, 1), -0.1734, 1e-4);
  EXPECT_NEAR(image.geometry.spacing_mm[0], 0.6, 1e-4);
  EXPECT_NEAR(image.geometry.spacing_mm[1], 0.6, 1e-3);
  EXPECT_NEAR(image.geometry.spacing_mm[2], 4.0, 1e-3);
  std::set<int> labels(image.voxels.begin(), image.voxels.end());
  EXPECT_EQ(labels, (std::set<int>{0, 1, 2}));
}

TEST(NiftiRead, RealTotalSegmentatorLpsAffine) {
  const fs::path file = shared_real_dir() / "totalseg_example_seg_mr.nii.gz";
  if (!fs::exists(file)) GTEST_SKIP() << "shared real data absent: " << file;
  const segmentation::LabelImage image = segmentation::read_label_image(file);
  const segmentation::NiftiHeaderInfo info = segmentation::read_nifti_header(file);
  EXPECT_EQ(info.frame_source, "sform");
  EXPECT_EQ(info.qform_code, 0);
  expect_affine_near(image.geometry.voxel_to_world, describe({file})[0]["affine"], "totalseg");
  EXPECT_NEAR(image.geometry.voxel_to_world(0, 0), -3.0, 1e-6);  // LPS voxel order: x flipped
  EXPECT_NEAR(image.geometry.voxel_to_world(1, 1), -3.0, 1e-6);
  std::set<int> labels(image.voxels.begin(), image.voxels.end());
  EXPECT_GT(labels.size(), 10u);
  EXPECT_LE(*labels.rbegin(), 49);
}

Eigen::Matrix4d oblique_affine() {
  Eigen::Matrix4d affine;
  affine << 0.6, 0.0, 0.0, -98.1661,  //
      0.0, 0.5744, 1.1561, -105.4667,  //
      0.0, -0.1734, 3.8293, -39.1754,  //
      0.0, 0.0, 0.0, 1.0;
  return affine;
}

segmentation::LabelImage sample_labels(std::int32_t largest) {
  segmentation::LabelImage image;
  image.geometry.dims = {9, 6, 5};
  image.geometry.voxel_to_world = oblique_affine();
  image.geometry.spacing_mm = {0.6, 0.6, 4.0};
  image.voxels.resize(9 * 6 * 5);
  for (std::size_t v = 0; v < image.voxels.size(); ++v)
    image.voxels[v] = static_cast<std::int32_t>((v * 7919) % 7) - 1;
  image.voxels[3] = largest;
  return image;
}

TEST(NiftiWrite, RoundTripThroughOurReaderAndNibabel) {
  testing::ScratchDir scratch("nifti_write");
  struct Case {
    std::string name;
    segmentation::NiftiVersion version;
    std::int32_t largest;
    std::string dtype;
  };
  const std::vector<Case> cases = {{"a.nii", segmentation::NiftiVersion::nifti1, 6, "int16"},
                                   {"b.nii.gz", segmentation::NiftiVersion::nifti1, 6, "int16"},
                                   {"c.nii", segmentation::NiftiVersion::nifti2, 6, "int16"},
                                   {"d.nii.gz", segmentation::NiftiVersion::nifti2, 70000, "int32"}};
  std::vector<fs::path> files;
  for (const Case& c : cases) {
    const segmentation::LabelImage image = sample_labels(c.largest);
    const fs::path file = scratch.path() / c.name;
    segmentation::write_label_image(file, image, c.version);
    files.push_back(file);
    const segmentation::LabelImage back = segmentation::read_label_image(file);
    EXPECT_EQ(back.voxels, image.voxels) << c.name;
    EXPECT_EQ(back.geometry.dims, image.geometry.dims);
    EXPECT_TRUE(back.geometry.voxel_to_world.isApprox(image.geometry.voxel_to_world, 1e-6))
        << c.name;
    const segmentation::NiftiHeaderInfo info = segmentation::read_nifti_header(file);
    EXPECT_EQ(info.version, c.version) << c.name;
    EXPECT_EQ(info.datatype_name, c.dtype == "int16" ? "INT16" : "INT32");
    run_peer("dump " + quoted(file) + " " + testing::quoted(fs::path(file.string() + ".f64")));
    const std::vector<double> theirs = testing::read_raw_doubles(file.string() + ".f64");
    ASSERT_EQ(theirs.size(), image.voxels.size());
    for (std::size_t v = 0; v < theirs.size(); ++v) ASSERT_EQ(theirs[v], image.voxels[v]);
  }
  const Json peers = describe(files);
  for (std::size_t f = 0; f < files.size(); ++f) {
    expect_affine_near(oblique_affine(), peers[f]["affine"], files[f].string());
    EXPECT_EQ(peers[f]["version"].get<int>(), cases[f].version == segmentation::NiftiVersion::nifti2 ? 2 : 1);
    EXPECT_EQ(peers[f]["dtype"].get<std::string>(), cases[f].dtype);
  }
  // .nii.gz really is gzip; no temporary file is left behind.
  std::ifstream gz(scratch.path() / "b.nii.gz", std::ios::binary);
  EXPECT_EQ(gz.get(), 0x1f);
  EXPECT_EQ(gz.get(), 0x8b);
  for (const auto& entry : fs::directory_iterator(scratch.path()))
    EXPECT_NE(entry.path().filename().string().rfind(".tmp", 0), 0u) << entry.path();
}

TEST(NiftiWrite, IntensityRoundTrip) {
  testing::ScratchDir scratch("nifti_write_intensity");
  segmentation::IntensityImage image;
  image.geometry.dims = {4, 3, 2};
  image.geometry.voxel_to_world = oblique_affine();
  image.voxels = {0.5f, -1.25f, 3e5f, 7.0f, 0, 1, 2, 3, 4, 5, 6, 7,
                  8,    9,      10,   11,   12, 13, 14, 15, 16, 17, 18, 19};
  const fs::path file = scratch.path() / "mr.nii.gz";
  segmentation::write_intensity_image(file, image);
  EXPECT_EQ(segmentation::read_intensity_image(file).voxels, image.voxels);
  run_peer("dump " + quoted(file) + " " + quoted(scratch.path() / "mr.f64"));
  const std::vector<double> theirs = testing::read_raw_doubles(scratch.path() / "mr.f64");
  ASSERT_EQ(theirs.size(), image.voxels.size());
  for (std::size_t v = 0; v < theirs.size(); ++v) EXPECT_EQ(theirs[v], image.voxels[v]);
}

TEST(NiftiWrite, FailedWriteLeavesNothing) {
  testing::ScratchDir scratch("nifti_write_fail");
  const fs::path blocker = scratch.path() / "file_not_folder";
  std::ofstream(blocker) << "x";
  EXPECT_ANY_THROW(segmentation::write_label_image(blocker / "labels.nii.gz", sample_labels(1)));
  EXPECT_THROW(segmentation::write_label_image(scratch.path() / "labels.img", sample_labels(1)), pipeline::UsageError);
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(scratch.path())) ++entries;
  EXPECT_EQ(entries, 1u);  // only the blocker
}

}  // namespace
}  // namespace prostasim::segmentation
