// NIfTI writes on a full disk (a 16 KiB tmpfs): nifti_image_write reported nothing and a
// truncated labels .nii.gz was left under its final name. Now: an error naming the file, no
// temporary left, the previous file kept.
#include <gtest/gtest.h>

#include <string>

#include "tiny_tmpfs.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/nifti_io.hpp"

namespace prostasim::segmentation {
namespace {

// Labels that do not compress below the disk's size: 64 x 64 x 16 int16 voxels of noise.
segmentation::LabelImage noisy_labels(std::int64_t nz) {
  segmentation::LabelImage image;
  image.geometry.dims = {64, 64, nz};
  image.geometry.voxel_to_world = Eigen::Matrix4d::Identity();
  image.geometry.spacing_mm = {1.0, 1.0, 1.0};
  image.voxels.resize(static_cast<std::size_t>(image.geometry.voxel_count()));
  unsigned state = 7;
  for (auto& v : image.voxels) {
    state = state * 1103515245u + 12345u;
    v = static_cast<std::int32_t>((state >> 8) % 30000);
  }
  return image;
}

TEST(NiftiFullDisk, FailedWriteIsAnErrorAndLeavesOnlyThePreviousFile) {
  testing::TinyTmpfs disk("nifti");
  if (!disk.available()) GTEST_SKIP() << disk.why();
  for (const char* name : {"labels_clean.nii.gz", "labels.nii"}) {
    SCOPED_TRACE(name);
    const auto target = disk.path() / name;
    segmentation::write_label_image(target, noisy_labels(1));  // 8 KiB of voxels: fits
    const auto previous = std::filesystem::file_size(target);
    std::string message = "NO EXCEPTION";
    try {
      segmentation::write_label_image(target, noisy_labels(16));
    } catch (const pipeline::InternalError& e) {
      message = e.what();
    }
    EXPECT_NE(message.find(name), std::string::npos) << message;
    EXPECT_NE(message.find("No space left on device"), std::string::npos) << message;
    EXPECT_EQ(std::filesystem::file_size(target), previous);
    EXPECT_EQ(segmentation::read_label_image(target).voxels, noisy_labels(1).voxels);
    EXPECT_EQ(disk.listing(), std::string(name) + " ");
    std::filesystem::remove(target);
  }
}

TEST(NiftiFullDisk, Nifti2WriteFailsTheSameWay) {
  testing::TinyTmpfs disk("nifti2");
  if (!disk.available()) GTEST_SKIP() << disk.why();
  EXPECT_THROW(segmentation::write_label_image(disk.path() / "l.nii.gz", noisy_labels(16), segmentation::NiftiVersion::nifti2),
               pipeline::InternalError);
  EXPECT_EQ(disk.listing(), "");
}

}  // namespace
}  // namespace prostasim::segmentation
