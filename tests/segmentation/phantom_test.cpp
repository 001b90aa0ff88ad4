// The synthetic pelvis: anatomy invariants (sizes, topology, contacts, markers), determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/label_ops.hpp"
#include "prostasim/segmentation/phantom.hpp"

namespace prostasim::segmentation {
namespace {

const segmentation::OrganIds canonical_ids = {{"adipose", 1},    {"prostate", 2},   {"bladder", 3},
                                {"rectal_wall", 4}, {"pubic_bone", 5}, {"spine", 6}};

const segmentation::Phantom& default_phantom() {
  static const segmentation::Phantom phantom = segmentation::generate_phantom(segmentation::PhantomParameters{}, canonical_ids);
  return phantom;
}

std::int64_t count(const segmentation::LabelImage& image, std::int32_t label) {
  return std::count(image.voxels.begin(), image.voxels.end(), label);
}

std::vector<bool> mask(const segmentation::LabelImage& image, std::int32_t label) {
  std::vector<bool> m(image.voxels.size());
  for (std::size_t v = 0; v < m.size(); ++v) m[v] = image.voxels[v] == label;
  return m;
}

TEST(Phantom, OrganVolumesAreAnatomicallyPlausible) {
  const segmentation::Phantom& p = default_phantom();
  const double voxel_mm3 = p.labels.geometry.voxel_volume_mm3();
  EXPECT_DOUBLE_EQ(voxel_mm3, 1.0);
  // Prostate: an ellipsoid of 40 x 30 x 35 mm is 22.0 cm^3; the rectal wall cuts a little off.
  const double prostate_cm3 = count(p.labels, 2) * voxel_mm3 / 1000.0;
  EXPECT_GT(prostate_cm3, 17.0);
  EXPECT_LT(prostate_cm3, 26.0);
  EXPECT_GT(count(p.labels, 5) * voxel_mm3, 10000.0);  // pubic bone above 10 cm^3
  EXPECT_GT(count(p.labels, 3) * voxel_mm3, 40000.0);  // a moderately filled bladder
  EXPECT_GT(count(p.labels, 6) * voxel_mm3, 10000.0);
  EXPECT_GT(count(p.labels, 4) * voxel_mm3, 10000.0);
  EXPECT_EQ(p.labels.geometry.dims, (std::array<std::int64_t, 3>{120, 120, 100}));
}

TEST(Phantom, EachOrganIsOneConnectedPieceAndTheLumenOpensInferiorly) {
  const segmentation::Phantom& p = default_phantom();
  const auto& g = p.labels.geometry;
  for (std::int32_t label = 0; label <= 6; ++label) {
    const segmentation::Components c = segmentation::connected_components(g, mask(p.labels, label));
    EXPECT_EQ(c.sizes.size(), 1u) << "label " << label;
  }
  // The lumen (label 0) reaches the inferior face (k = 0) and no other face.
  std::int64_t on_inferior = 0, on_other = 0;
  for (std::int64_t k = 0; k < g.dims[2]; ++k)
    for (std::int64_t j = 0; j < g.dims[1]; ++j)
      for (std::int64_t i = 0; i < g.dims[0]; ++i) {
        const bool face = i == 0 || j == 0 || i == g.dims[0] - 1 || j == g.dims[1] - 1 ||
                          k == g.dims[2] - 1;
        if (p.labels.at(i, j, k) != 0) continue;
        if (k == 0) ++on_inferior;
        else if (face) ++on_other;
      }
  const double r = p.geometry.rectal_lumen_radius_mm;
  EXPECT_NEAR(on_inferior, 3.14159 * r * r, 0.1 * 3.14159 * r * r);
  EXPECT_EQ(on_other, 0);
}

TEST(Phantom, ProstateAbutsRectalWallAndBladderWithoutGaps) {
  const segmentation::Phantom& p = default_phantom();
  const auto& g = p.labels.geometry;
  std::map<std::pair<int, int>, std::int64_t> faces;
  std::int64_t one_voxel_gaps = 0;
  for (std::int64_t k = 1; k + 1 < g.dims[2]; ++k)
    for (std::int64_t j = 1; j + 1 < g.dims[1]; ++j)
      for (std::int64_t i = 1; i + 1 < g.dims[0]; ++i) {
        const int a = p.labels.at(i, j, k);
        const int neighbours[3][2] = {{p.labels.at(i - 1, j, k), p.labels.at(i + 1, j, k)},
                                      {p.labels.at(i, j - 1, k), p.labels.at(i, j + 1, k)},
                                      {p.labels.at(i, j, k - 1), p.labels.at(i, j, k + 1)}};
        for (const auto& n : neighbours) {
          if (n[1] != a) ++faces[{std::min(a, n[1]), std::max(a, n[1])}];
          // A one-voxel layer of adipose between two organs.
          if (a == 1 && n[0] > 1 && n[1] > 1) ++one_voxel_gaps;
        }
      }
  EXPECT_GT((faces[{2, 4}]), 200);  // prostate - rectal wall interface (mm^2 at 1 mm)
  EXPECT_GT((faces[{2, 3}]), 100);  // prostate - bladder
  EXPECT_EQ((faces[{2, 5}]), 0);    // the pubic bone stands off the prostate
  EXPECT_EQ(one_voxel_gaps, 0);
}

TEST(Phantom, OrgansAreAtLeastFourVoxelsThickWhereTheyAreMeantToBe) {
  // The rectal wall: along the posterior ray from the lumen axis, about 4.5 mm of wall.
  const segmentation::Phantom& p = default_phantom();
  const auto& g = p.labels.geometry;
  const Eigen::Vector3d axis = p.geometry.rectal_axis_point_mm;
  const Eigen::Matrix4d to_voxel = g.voxel_to_world.inverse();
  int wall_voxels = 0;
  for (double t = 0; t < 25; t += 1.0) {
    const Eigen::Vector4d v = to_voxel * Eigen::Vector4d(axis.x(), axis.y() - t, axis.z(), 1);
    if (p.labels.at(std::llround(v.x()), std::llround(v.y()), std::llround(v.z())) == 4) ++wall_voxels;
  }
  EXPECT_GE(wall_voxels, 4);
  EXPECT_LE(wall_voxels, 6);
  // Hardly any voxel is one voxel thin (staircase spurs on curved surfaces are removed; without
  // that clean-up there are ~200). A handful remain where three tissues meet at a corner.
  std::int64_t thin = 0;
  for (std::int64_t k = 1; k + 1 < g.dims[2]; ++k)
    for (std::int64_t j = 1; j + 1 < g.dims[1]; ++j)
      for (std::int64_t i = 1; i + 1 < g.dims[0]; ++i) {
        const int a = p.labels.at(i, j, k);
        if (a == 0) continue;
        thin += (p.labels.at(i - 1, j, k) != a && p.labels.at(i + 1, j, k) != a) ||
                (p.labels.at(i, j - 1, k) != a && p.labels.at(i, j + 1, k) != a) ||
                (p.labels.at(i, j, k - 1) != a && p.labels.at(i, j, k + 1) != a);
      }
  EXPECT_LE(thin, 20);
}

TEST(Phantom, MarkersSitOnTheProstateSurfaceAndSixAndEightFaceTheRectum) {
  const segmentation::Phantom& p = default_phantom();
  ASSERT_EQ(p.markers.size(), 8u);
  const auto& g = p.labels.geometry;
  const Eigen::Matrix4d to_voxel = g.voxel_to_world.inverse();
  for (const segmentation::PhantomMarker& m : p.markers) {
    EXPECT_EQ(m.id, static_cast<int>(&m - &p.markers[0]) + 1);
    // Within 1.5 mm there is prostate, and within 1.5 mm there is something else.
    bool near_prostate = false, near_other = false;
    for (int dk = -1; dk <= 1; ++dk)
      for (int dj = -1; dj <= 1; ++dj)
        for (int di = -1; di <= 1; ++di) {
          const Eigen::Vector4d v = to_voxel * Eigen::Vector4d(m.position_mm.x() + di, m.position_mm.y() + dj,
                                                               m.position_mm.z() + dk, 1.0);
          const int label = p.labels.at(std::llround(v.x()), std::llround(v.y()), std::llround(v.z()));
          (label == 2 ? near_prostate : near_other) = true;
        }
    EXPECT_TRUE(near_prostate && near_other) << "marker " << m.id;
  }
  // Markers 6 and 8 are the two nearest the rectal lumen axis.
  auto axis_distance = [&](const Eigen::Vector3d& x) {
    const Eigen::Vector3d d = x - p.geometry.rectal_axis_point_mm;
    return (d - d.dot(p.geometry.rectal_axis_direction) * p.geometry.rectal_axis_direction).norm();
  };
  std::vector<std::pair<double, int>> by_distance;
  for (const segmentation::PhantomMarker& m : p.markers) by_distance.push_back({axis_distance(m.position_mm), m.id});
  std::sort(by_distance.begin(), by_distance.end());
  EXPECT_EQ(std::min(by_distance[0].second, by_distance[1].second), 6);
  EXPECT_EQ(std::max(by_distance[0].second, by_distance[1].second), 8);
  const double outer = p.geometry.rectal_lumen_radius_mm + p.geometry.rectal_wall_thickness_mm;
  EXPECT_NEAR(by_distance[0].first, outer, 1.0);  // on the wall's outer surface
}

TEST(Phantom, DeterministicForASeedAndDifferentAcrossSeeds) {
  segmentation::PhantomParameters small;
  small.spacing_mm = 2.0;
  const segmentation::Phantom a = segmentation::generate_phantom(small, canonical_ids);
  const segmentation::Phantom b = segmentation::generate_phantom(small, canonical_ids);
  EXPECT_EQ(a.labels.voxels, b.labels.voxels);
  EXPECT_EQ(a.mr.voxels, b.mr.voxels);
  small.seed = 2;
  const segmentation::Phantom c = segmentation::generate_phantom(small, canonical_ids);
  EXPECT_NE(a.labels.voxels, c.labels.voxels);  // the shape ripple changes with the seed
  EXPECT_NE(a.mr.voxels, c.mr.voxels);
}

TEST(Phantom, TiltRotatesTheRectalAxisAndMrContrastsFollowTheLabels) {
  segmentation::PhantomParameters tilted;
  tilted.spacing_mm = 2.0;
  tilted.pelvic_tilt_deg = 15.0;
  const segmentation::Phantom p = segmentation::generate_phantom(tilted, canonical_ids);
  EXPECT_NEAR(p.geometry.rectal_axis_direction.z(), std::cos(15.0 * 3.14159265358979 / 180.0), 1e-12);
  std::map<int, double> mean;
  std::map<int, std::int64_t> n;
  for (std::size_t v = 0; v < p.labels.voxels.size(); ++v) {
    mean[p.labels.voxels[v]] += p.mr.voxels[v];
    ++n[p.labels.voxels[v]];
  }
  for (auto& [label, total] : mean) total /= static_cast<double>(n[label]);
  EXPECT_GT(mean[3], mean[1]);  // bladder (urine) brightest in T2
  EXPECT_GT(mean[1], mean[2]);  // then adipose, then prostate
  EXPECT_GT(mean[2], mean[4]);  // then the rectal wall
  EXPECT_LT(mean[0], 100.0);    // air: Rician noise floor only
}

TEST(Phantom, OutOfRangeParametersAreUsageErrors) {
  segmentation::PhantomParameters bad;
  bad.scale = 3.0;
  EXPECT_THROW(segmentation::generate_phantom(bad, canonical_ids), pipeline::UsageError);
  EXPECT_THROW(segmentation::PhantomParameters::from_json({{"sclae", 1.0}}, "test.json"), pipeline::UsageError);
  EXPECT_EQ(segmentation::PhantomParameters::from_json({{"scale", 1.1}}, "test.json").scale, 1.1);
}

}  // namespace
}  // namespace prostasim::segmentation
