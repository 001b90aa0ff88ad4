// The segment stage's choices and report pieces: the resampling spacing, the organs present and
// the per-organ figures, on small volumes with known answers.
#include <gtest/gtest.h>

#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/segmentation_report.hpp"
#include "prostasim/segmentation/spacing_choice.hpp"

namespace prostasim::segmentation {
namespace {

segmentation::ImageGeometry grid_with_spacing(double sx, double sy, double sz) {
  segmentation::ImageGeometry geometry;
  geometry.dims = {4, 4, 4};
  geometry.spacing_mm = {sx, sy, sz};
  geometry.voxel_to_world.diagonal().head<3>() = Eigen::Vector3d(sx, sy, sz);
  return geometry;
}

TEST(SpacingChoice, AutoResamplesOnlyMarkedlyAnisotropicVoxelsToAtLeastOneMillimetre) {
  EXPECT_EQ(segmentation::choose_isotropic_spacing("auto", grid_with_spacing(0.6, 0.6, 4.0)).spacing_mm, 1.0);
  EXPECT_EQ(segmentation::choose_isotropic_spacing("auto", grid_with_spacing(1.2, 1.2, 3.0)).spacing_mm, 1.2);
  EXPECT_EQ(segmentation::choose_isotropic_spacing("auto", grid_with_spacing(1.0, 1.0, 1.5)).spacing_mm, 0.0);
  EXPECT_NE(segmentation::choose_isotropic_spacing("auto", grid_with_spacing(1.0, 1.0, 1.5)).reason.find("kept"),
            std::string::npos);
}

TEST(SpacingChoice, NumbersAreTakenAsGivenAndMalformedOnesNameTheOption) {
  EXPECT_EQ(segmentation::choose_isotropic_spacing("0.8", grid_with_spacing(1, 1, 1)).spacing_mm, 0.8);
  EXPECT_EQ(segmentation::choose_isotropic_spacing("0", grid_with_spacing(0.5, 0.5, 5)).spacing_mm, 0.0);
  for (const char* bad : {"", "1.5mm", "fast", "-1", "11", "nan"}) {
    try {
      segmentation::choose_isotropic_spacing(bad, grid_with_spacing(1, 1, 1));
      ADD_FAILURE() << "accepted --spacing '" << bad << "'";
    } catch (const pipeline::UsageError& error) {
      EXPECT_NE(std::string(error.what()).find("--spacing"), std::string::npos) << error.what();
    }
  }
}

TEST(SegmentationReport, OrgansPresentKeepTableOrderAndTheSummaryCountsVoxels) {
  segmentation::OrganTable organs;
  organs.add({1, "adipose", segmentation::OrganKind::soft});
  organs.add({2, "prostate", segmentation::OrganKind::soft});
  organs.add({5, "pubic_bone", segmentation::OrganKind::rigid});
  segmentation::LabelImage image;
  image.geometry = grid_with_spacing(2, 2, 2);
  image.voxels.assign(64, 1);
  for (int i = 0; i < 8; ++i) image.voxels[static_cast<std::size_t>(i)] = 5;
  const segmentation::OrganTable present = segmentation::organs_present(image, organs);
  ASSERT_EQ(present.organs().size(), 2u);
  EXPECT_EQ(present.organs()[0].name, "adipose");
  EXPECT_EQ(present.organs()[1].name, "pubic_bone");

  segmentation::CleaningReport cleaning;
  cleaning.absent_organs = {"prostate"};
  const nlohmann::json report = segmentation::clean_label_report(image, present, cleaning, nullptr);
  EXPECT_EQ(report["organs"]["adipose"]["voxel_count"].get<std::int64_t>(), 56);
  EXPECT_DOUBLE_EQ(report["organs"]["pubic_bone"]["volume_mm3"].get<double>(), 8 * 8.0);
  EXPECT_EQ(report["absent_organs"][0], "prostate");
  EXPECT_FALSE(report["cleaning"].contains("organs"));
  const std::string text = segmentation::organ_summary_text(report);
  EXPECT_NE(text.find("absent organs: prostate"), std::string::npos) << text;
  EXPECT_NE(text.find("pubic_bone"), std::string::npos) << text;
}

}  // namespace
}  // namespace prostasim::segmentation
