// Label operations and the clean-up of prostasim-segment, on small volumes with known answers.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include <Eigen/Geometry>

#include "canonical_organs.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/label_cleaning.hpp"
#include "prostasim/segmentation/label_ops.hpp"

namespace prostasim::segmentation {
namespace {

segmentation::LabelImage blank(std::int64_t nx, std::int64_t ny, std::int64_t nz, std::int32_t fill) {
  segmentation::LabelImage image;
  image.geometry.dims = {nx, ny, nz};
  image.voxels.assign(static_cast<std::size_t>(nx * ny * nz), fill);
  return image;
}

void fill_box(segmentation::LabelImage& image, std::array<std::int64_t, 3> lo, std::array<std::int64_t, 3> hi,
              std::int32_t label) {
  for (std::int64_t k = lo[2]; k <= hi[2]; ++k)
    for (std::int64_t j = lo[1]; j <= hi[1]; ++j)
      for (std::int64_t i = lo[0]; i <= hi[0]; ++i) image.at(i, j, k) = label;
}

std::int64_t count(const segmentation::LabelImage& image, std::int32_t label) {
  return std::count(image.voxels.begin(), image.voxels.end(), label);
}

TEST(LabelOps, SixConnectivityAndLargestComponent) {
  segmentation::LabelImage image = blank(10, 10, 10, 1);
  fill_box(image, {1, 1, 1}, {3, 3, 3}, 2);  // 27 voxels
  fill_box(image, {4, 4, 4}, {4, 4, 4}, 2);  // touches the block only at a corner: separate
  fill_box(image, {7, 7, 7}, {8, 8, 8}, 2);  // 8 voxels
  const segmentation::KeepLargestReport report = segmentation::keep_largest_component(image, 2, 1);
  EXPECT_EQ(report.components_found, 3);
  EXPECT_EQ(report.components_dropped, 2);
  EXPECT_EQ(report.dropped_voxels, 9);
  EXPECT_EQ(count(image, 2), 27);
}

TEST(LabelOps, HolesAreFilledButEnclosedOrgansAndOpenCavitiesAreNot) {
  segmentation::LabelImage image = blank(12, 12, 12, 1);
  fill_box(image, {2, 2, 2}, {9, 9, 9}, 3);  // a bladder block
  fill_box(image, {4, 4, 4}, {5, 5, 5}, 0);  // an enclosed void: a hole
  fill_box(image, {7, 7, 7}, {7, 7, 7}, 2);  // an enclosed other organ: not a hole
  fill_box(image, {4, 7, 4}, {4, 11, 4}, 1);  // a channel of adipose to the border: not a hole
  const std::int64_t filled = segmentation::fill_holes(image, 3, {0, 1});
  EXPECT_EQ(filled, 8);
  EXPECT_EQ(image.at(4, 4, 4), 3);
  EXPECT_EQ(image.at(7, 7, 7), 2);
  EXPECT_EQ(image.at(4, 8, 4), 1);
}

TEST(LabelOps, EnclosedVoidsTakeTheirNeighbourButALumenInsideTheWallStays) {
  segmentation::LabelImage image = blank(12, 12, 12, 1);
  fill_box(image, {5, 5, 5}, {6, 6, 6}, 0);  // a void inside adipose
  fill_box(image, {1, 1, 1}, {4, 4, 10}, 4);  // a rectal wall block with a closed lumen
  fill_box(image, {2, 2, 2}, {3, 3, 9}, 0);
  const std::int64_t filled = segmentation::fill_enclosed_voids(image, 0, 4);
  EXPECT_EQ(filled, 8);
  EXPECT_EQ(image.at(5, 5, 5), 1);
  EXPECT_EQ(image.at(2, 2, 5), 0);
}

TEST(LabelOps, ThinGapsBetweenOrgansCloseThickLayersStay) {
  segmentation::LabelImage image = blank(20, 3, 3, 1);
  for (std::int64_t j = 0; j < 3; ++j)
    for (std::int64_t k = 0; k < 3; ++k) {
      image.at(2, j, k) = 2;   // organ, 1-voxel adipose gap, organ
      image.at(4, j, k) = 3;
      image.at(10, j, k) = 3;  // organ, 4-voxel adipose layer, organ
      image.at(15, j, k) = 4;
    }
  const std::int64_t closed = segmentation::close_thin_gaps(image, 1, 2);
  EXPECT_EQ(image.at(3, 1, 1), 2);
  EXPECT_EQ(image.at(12, 1, 1), 1);
  EXPECT_EQ(closed, 9);
}

TEST(LabelOps, ClosingFillsANotchOnlyFromSurroundingTissue) {
  segmentation::LabelImage image = blank(15, 15, 15, 1);
  fill_box(image, {3, 3, 3}, {11, 11, 11}, 2);
  fill_box(image, {7, 3, 3}, {7, 11, 6}, 1);  // a one-voxel slot cut into the block
  const std::int64_t claimed = segmentation::close_label(image, 2, 2, 1);
  EXPECT_GT(claimed, 0);
  EXPECT_EQ(image.at(7, 8, 5), 2);
  EXPECT_EQ(image.at(1, 1, 1), 1);  // far outside stays
}

Eigen::Matrix4d oblique_frame() {
  Eigen::Matrix4d affine = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d rotation =
      (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitZ()))
          .toRotationMatrix();
  affine.topLeftCorner<3, 3>() = rotation * Eigen::Vector3d(0.6, 0.6, 4.0).asDiagonal();
  affine.topRightCorner<3, 1>() = Eigen::Vector3d(-98.2, -105.5, -39.2);
  return affine;
}

TEST(LabelOps, IsotropicResamplingKeepsTheObliqueWorldFrame) {
  segmentation::LabelImage image = blank(40, 30, 6, 0);
  image.geometry.voxel_to_world = oblique_frame();
  image.geometry.spacing_mm = {0.6, 0.6, 4.0};
  fill_box(image, {10, 8, 2}, {29, 21, 3}, 2);  // 12 x 8.4 x 8 mm
  const segmentation::LabelImage out = segmentation::resample_isotropic(image, 1.0);
  EXPECT_EQ(out.geometry.dims, (std::array<std::int64_t, 3>{24, 18, 24}));
  // Same orientation: the axes are parallel to the input's.
  const Eigen::Matrix3d in_axes = image.geometry.voxel_to_world.topLeftCorner<3, 3>();
  const Eigen::Matrix3d out_axes = out.geometry.voxel_to_world.topLeftCorner<3, 3>();
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(out_axes.col(a).norm(), 1.0, 1e-12);
    EXPECT_NEAR(out_axes.col(a).dot(in_axes.col(a).normalized()), 1.0, 1e-12);
  }
  // Same physical box: the corner of the grid (voxel edge) lands at the same world point.
  const Eigen::Vector3d in_corner = image.geometry.world_point(-0.5, -0.5, -0.5);
  const Eigen::Vector3d out_corner = out.geometry.world_point(-0.5, -0.5, -0.5);
  EXPECT_LT((in_corner - out_corner).norm(), 0.3);  // 30 x 0.6 = 18 mm exactly; 24 mm; 18 mm
  // The prostate keeps its volume and centroid (nearest label, so within a voxel).
  auto centroid = [](const segmentation::LabelImage& im) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    std::int64_t n = 0;
    for (std::int64_t k = 0; k < im.geometry.dims[2]; ++k)
      for (std::int64_t j = 0; j < im.geometry.dims[1]; ++j)
        for (std::int64_t i = 0; i < im.geometry.dims[0]; ++i)
          if (im.at(i, j, k) == 2) {
            sum += im.geometry.world_point(i, j, k);
            ++n;
          }
    return Eigen::Vector3d(sum / n);
  };
  EXPECT_LT((centroid(image) - centroid(out)).norm(), 0.5);
  const double in_volume = count(image, 2) * image.geometry.voxel_volume_mm3();
  const double out_volume = count(out, 2) * out.geometry.voxel_volume_mm3();
  EXPECT_NEAR(out_volume / in_volume, 1.0, 0.1);
}

// An extent that is not a whole number of new voxels (5 slices of 10 mm to 3 mm: 16.7 voxels):
// the grid keeps the whole voxels that fit, so its outer faces stay within the input's box (the
// nearest count, 17, reached 0.5 mm beyond each end), centred, short by under one new voxel.
TEST(LabelOps, IsotropicResamplingStaysWithinTheInputsBox) {
  segmentation::LabelImage image = blank(8, 7, 5, 1);
  Eigen::Matrix4d affine = oblique_frame();
  const Eigen::Matrix3d rotation = affine.topLeftCorner<3, 3>() *
                                   Eigen::Vector3d(1 / 0.6, 1 / 0.6, 1 / 4.0).asDiagonal();
  affine.topLeftCorner<3, 3>() = rotation * Eigen::Vector3d(3.0, 3.5, 10.0).asDiagonal();
  image.geometry.voxel_to_world = affine;
  image.geometry.spacing_mm = {3.0, 3.5, 10.0};
  const segmentation::LabelImage out = segmentation::resample_isotropic(image, 3.0);
  // 24 / 3 = 8 exactly (kept whole despite float noise), 24.5 / 3 = 8.17, 50 / 3 = 16.67.
  EXPECT_EQ(out.geometry.dims, (std::array<std::int64_t, 3>{8, 8, 16}));
  const Eigen::Matrix4d to_input = image.geometry.voxel_to_world.inverse();
  const std::array<double, 3> extent_mm{24.0, 24.5, 50.0};
  for (int corner = 0; corner < 8; ++corner) {
    Eigen::Vector3d ijk;
    for (int a = 0; a < 3; ++a) ijk[a] = (corner >> a & 1) ? double(out.geometry.dims[a]) - 0.5 : -0.5;
    const Eigen::Vector3d world = out.geometry.world_point(ijk[0], ijk[1], ijk[2]);
    const Eigen::Vector3d in = (to_input * world.homogeneous()).head<3>();
    for (int a = 0; a < 3; ++a) {
      // Within the input's outer faces, and centred: the gap at either end is half the shortfall.
      const double spacing = image.geometry.spacing_mm[a];
      const double gap_mm = ((corner >> a & 1) ? double(image.geometry.dims[a]) - 0.5 - in[a] : in[a] + 0.5) * spacing;
      const double shortfall_mm = extent_mm[a] - double(out.geometry.dims[a]) * 3.0;
      EXPECT_GE(gap_mm, -1e-9) << "axis " << a << " corner " << corner;
      EXPECT_NEAR(gap_mm, shortfall_mm / 2, 1e-9) << "axis " << a;
      EXPECT_LT(shortfall_mm, 3.0);
    }
  }
}

TEST(LabelOps, ReframeKeepsWorldPositions) {
  segmentation::LabelImage image = blank(5, 5, 5, 0);
  image.geometry.voxel_to_world = oblique_frame();
  image.at(2, 3, 4) = 7;
  const segmentation::LabelImage out = segmentation::reframe(image, {-3, 1, 2}, {6, 4, 8}, 9);
  EXPECT_EQ(out.geometry.dims, (std::array<std::int64_t, 3>{10, 4, 7}));
  EXPECT_EQ(out.at(5, 2, 2), 7);
  EXPECT_LT((out.geometry.world_point(5, 2, 2) - image.geometry.world_point(2, 3, 4)).norm(), 1e-9);
  EXPECT_EQ(out.at(0, 0, 6), 9);  // padding outside the input
}

TEST(LabelCleaning, MappingRefusesForeignMapsAndUnknownOrgans) {
  const segmentation::OrganTable organs = testing::canonical_organs();
  segmentation::LabelImage raw = blank(4, 4, 4, 0);
  raw.at(1, 1, 1) = 1;
  raw.at(2, 2, 2) = 40;
  segmentation::LabelMapping mapping;
  mapping.organ_of_label = {{1, "prostate"}, {2, "prostate"}};
  segmentation::MappingReport report;
  try {
    segmentation::map_to_canonical(raw, mapping, organs, false, "map.nii", "t.csv", report);
    ADD_FAILURE() << "a label value missing from the table was accepted";
  } catch (const pipeline::InputError& e) {  // the advice says how a driver user sets it, too
    EXPECT_NE(std::string(e.what()).find("[stages.segment.parameters] ignore_unmapped = true"),
              std::string::npos) << e.what();
  }
  segmentation::MappingReport relaxed;
  const segmentation::LabelImage mapped = segmentation::map_to_canonical(raw, mapping, organs, true, "map.nii", "t.csv", relaxed);
  EXPECT_EQ(mapped.at(1, 1, 1), 2);
  EXPECT_EQ(mapped.at(2, 2, 2), 0);
  EXPECT_EQ(relaxed.unmapped_label_voxels.at(40), 1);
  mapping.organ_of_label = {{7, "prostate"}};  // none of the table's labels occurs
  segmentation::MappingReport none;
  try {
    segmentation::map_to_canonical(raw, mapping, organs, true, "map.nii", "t.csv", none);
    ADD_FAILURE() << "no error";
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("none of the labels"), std::string::npos);
  }
  mapping.organ_of_label = {{1, "liver"}};
  segmentation::MappingReport unknown;
  EXPECT_THROW(segmentation::map_to_canonical(raw, mapping, organs, false, "map.nii", "t.csv", unknown), pipeline::InputError);
}

TEST(LabelCleaning, PartialSegmentationGetsAMarginBoxOfSurroundingTissue) {
  const segmentation::OrganTable organs = testing::canonical_organs();
  segmentation::LabelImage image = blank(60, 60, 60, 0);
  image.geometry.voxel_to_world.topLeftCorner<3, 3>() *= 0.5;
  image.geometry.spacing_mm = {0.5, 0.5, 0.5};
  fill_box(image, {20, 20, 20}, {39, 39, 39}, 2);  // a 10 mm prostate cube
  fill_box(image, {50, 50, 50}, {51, 51, 51}, 2);  // a stray fragment
  segmentation::CleaningOptions options;
  options.margin_mm = 5.0;
  segmentation::CleaningReport report;
  const segmentation::LabelImage clean = segmentation::clean_label_map(image, organs, options, report);
  EXPECT_TRUE(report.completed_partial);
  // The box: bounding box of everything labelled (20..51) grown by 10 voxels (5 mm), but never
  // beyond the input's extent (0..59): 10..59.
  EXPECT_EQ(clean.geometry.dims, (std::array<std::int64_t, 3>{50, 50, 50}));
  EXPECT_LT((clean.geometry.world_point(0, 0, 0) - image.geometry.world_point(10, 10, 10)).norm(), 1e-9);
  EXPECT_EQ(count(clean, 2), 20 * 20 * 20);
  EXPECT_EQ(count(clean, 0), 0);
  EXPECT_EQ(count(clean, 1), 50 * 50 * 50 - 8000);
  ASSERT_FALSE(report.organs.empty());
  const auto prostate = std::find_if(report.organs.begin(), report.organs.end(),
                                     [](const segmentation::OrganCleaning& c) { return c.name == "prostate"; });
  EXPECT_EQ(prostate->components.components_dropped, 1);
  EXPECT_EQ(prostate->components.dropped_voxels, 8);
  const std::set<std::string> absent(report.absent_organs.begin(), report.absent_organs.end());
  EXPECT_EQ(absent, (std::set<std::string>{"bladder", "rectal_wall", "pubic_bone", "spine"}));
}

TEST(LabelCleaning, PiecesDetachedFromTheBodyAreRemovedAndReported) {
  const segmentation::OrganTable organs = testing::canonical_organs();
  segmentation::LabelImage image = blank(20, 20, 20, 0);
  image.geometry.voxel_to_world.topLeftCorner<3, 3>() *= 2.0;  // 8 mm^3 voxels
  image.geometry.spacing_mm = {2.0, 2.0, 2.0};
  fill_box(image, {2, 2, 2}, {11, 11, 11}, 1);    // the body: adipose ...
  fill_box(image, {5, 5, 5}, {7, 7, 7}, 2);       // ... around a prostate
  fill_box(image, {15, 15, 15}, {16, 16, 16}, 1);  // a floating adipose piece (8 voxels)
  fill_box(image, {12, 12, 12}, {12, 12, 13}, 6);  // a spine piece touching the body only at a corner
  const LabelImage input = image;
  segmentation::CleaningOptions options;
  segmentation::CleaningReport report;
  const segmentation::LabelImage clean = segmentation::clean_label_map(image, organs, options, report);
  EXPECT_EQ(report.detached.count, 2);
  EXPECT_EQ(report.detached.voxels, 10);
  EXPECT_DOUBLE_EQ(report.detached.volume_mm3, 80.0);
  EXPECT_EQ(report.detached.organs, (std::vector<std::string>{"adipose", "spine"}));
  EXPECT_EQ(count(clean, 6), 0);
  EXPECT_EQ(count(clean, 1), 1000 - 27);
  EXPECT_EQ(count(clean, 2), 27);
  const std::set<std::string> absent(report.absent_organs.begin(), report.absent_organs.end());
  EXPECT_TRUE(absent.count("spine"));
  const nlohmann::json j = segmentation::to_json(report)["detached_pieces_removed"];
  EXPECT_EQ(j["count"], 2);
  EXPECT_DOUBLE_EQ(j["volume_cm3"].get<double>(), 0.08);
  EXPECT_NE(segmentation::detached_pieces_warning(report).find("2 pieces"), std::string::npos);

  // One body: nothing removed, the same map as without the step.
  image = input;
  fill_box(image, {12, 12, 12}, {19, 19, 19}, 0);
  segmentation::CleaningReport one_body;
  const segmentation::LabelImage same = segmentation::clean_label_map(image, organs, options, one_body);
  EXPECT_EQ(one_body.detached.count, 0);
  EXPECT_EQ(same.voxels, image.voxels);
  EXPECT_EQ(segmentation::detached_pieces_warning(one_body), "");
}

TEST(LabelCleaning, SummaryGivesVolumesWorldBoxesAndDice) {
  const segmentation::OrganTable organs = testing::canonical_organs();
  segmentation::LabelImage image = blank(10, 10, 10, 1);
  image.geometry.voxel_to_world(0, 0) = 2.0;
  image.geometry.voxel_to_world(0, 3) = 100.0;
  fill_box(image, {2, 2, 2}, {5, 5, 5}, 2);  // 64 voxels of 2 mm^3
  segmentation::LabelImage truth = image;
  fill_box(truth, {2, 2, 2}, {5, 5, 2}, 1);  // truth has 48 of them
  const nlohmann::json summary = segmentation::summarize_organs(image, organs, &truth);
  EXPECT_EQ(summary["prostate"]["voxel_count"].get<int>(), 64);
  EXPECT_DOUBLE_EQ(summary["prostate"]["volume_mm3"].get<double>(), 128.0);
  EXPECT_DOUBLE_EQ(summary["prostate"]["dice"].get<double>(), 2.0 * 48 / (64 + 48));
  EXPECT_DOUBLE_EQ(summary["prostate"]["bounding_box_world_mm"]["min"][0].get<double>(), 104.0);
  EXPECT_DOUBLE_EQ(summary["prostate"]["bounding_box_world_mm"]["max"][0].get<double>(), 110.0);
  EXPECT_FALSE(summary.contains("bladder"));
}

}  // namespace
}  // namespace prostasim::segmentation
