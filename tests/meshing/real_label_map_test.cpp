// The real MSD Task05 prostate mask (oblique affine, 0.6 x 0.6 x 4 mm voxels, written by other
// software): its zones mapped to prostate, an adipose margin around it, meshed; every node must
// lie inside the label map's world bounding box.
#include <filesystem>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "prostasim/meshing/mesh_quality.hpp"
#include "prostasim/meshing/volume_mesher.hpp"
#include "prostasim/segmentation/nifti_io.hpp"
#include "test_paths.hpp"

using namespace prostasim;
namespace fs = std::filesystem;

TEST(RealLabelMap, MsdProstateMeshesInsideItsWorldBoundingBox) {
  const fs::path path = prostasim::testing::shared_dir() / "data/real/msd_task05_prostate_mask_00.nii";
  if (!fs::exists(path)) GTEST_SKIP() << "shared data absent: " << path;
  segmentation::LabelImage labels = segmentation::read_label_image(path);
  const auto& g = labels.geometry;
  ASSERT_GT(std::abs(g.voxel_to_world(1, 2)), 0.5);  // oblique
  // Map zones 1, 2 -> prostate (2); adipose (1) within ~9 mm (15 in-plane voxels, 2 slices).
  std::int64_t lo[3] = {g.dims[0], g.dims[1], g.dims[2]}, hi[3] = {-1, -1, -1};
  for (std::int64_t k = 0; k < g.dims[2]; ++k)
    for (std::int64_t j = 0; j < g.dims[1]; ++j)
      for (std::int64_t i = 0; i < g.dims[0]; ++i)
        if (labels.at(i, j, k) != 0) {
          const std::int64_t ijk[3] = {i, j, k};
          for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], ijk[a]), hi[a] = std::max(hi[a], ijk[a]);
        }
  ASSERT_GE(hi[0], 0);
  const std::int64_t margin[3] = {15, 15, 2};
  for (std::int64_t k = 0; k < g.dims[2]; ++k)
    for (std::int64_t j = 0; j < g.dims[1]; ++j)
      for (std::int64_t i = 0; i < g.dims[0]; ++i) {
        auto& v = labels.at(i, j, k);
        if (v != 0) v = 2;
        else if (i >= lo[0] - margin[0] && i <= hi[0] + margin[0] && j >= lo[1] - margin[1] &&
                 j <= hi[1] + margin[1] && k >= lo[2] - margin[2] && k <= hi[2] + margin[2])
          v = 1;
      }
  segmentation::OrganTable organs;
  organs.add({1, "adipose", segmentation::OrganKind::soft});
  organs.add({2, "prostate", segmentation::OrganKind::soft});
  meshing::MeshSettings s;
  s.criteria.target_tet_count = 14000;
  const meshing::VolumeMeshResult r = meshing::mesh_label_image(labels, organs, s, path.string(), false);
  const meshing::MeshQuality q = meshing::compute_mesh_quality(r.mesh, r.facets, r.organ_voxel_volume_mm3);
  EXPECT_EQ(q.inverted, 0);
  EXPECT_NEAR(double(q.tets), 14000, 1400);
  for (const auto& organ : q.organs) {
    EXPECT_GT(organ.tets, 0);
    EXPECT_LT(std::abs(organ.volume_error), 0.06) << organ.name;  // 4 mm slices: coarse in z
  }
  // The world bounding box of the label map: its 8 corner voxel centres, half a voxel out.
  Eigen::Vector3d box_lo = Eigen::Vector3d::Constant(1e300), box_hi = -box_lo;
  for (int c = 0; c < 8; ++c) {
    const double i = (c & 1) ? g.dims[0] - 0.5 : -0.5, j = (c & 2) ? g.dims[1] - 0.5 : -0.5,
                 k = (c & 4) ? g.dims[2] - 0.5 : -0.5;
    const Eigen::Vector3d p = g.world_point(i, j, k);
    box_lo = box_lo.cwiseMin(p), box_hi = box_hi.cwiseMax(p);
  }
  // And tighter: every node maps back into the labelled block (oblique affine undone), up to the
  // mesher's surface-intersection tolerance (1e-3 of the domain's size, ~0.2 mm).
  const double slack_mm = 0.35;
  const Eigen::Matrix4d to_voxel = g.voxel_to_world.inverse();
  for (const auto& p : r.mesh.nodes) {
    for (int a = 0; a < 3; ++a) {
      ASSERT_GE(p[a], box_lo[a] - 1e-6);
      ASSERT_LE(p[a], box_hi[a] + 1e-6);
    }
    const Eigen::Vector3d v = (to_voxel * p.homogeneous()).head<3>();
    for (int a = 0; a < 3; ++a) {
      const double slack = slack_mm / g.voxel_to_world.col(a).head<3>().norm();
      ASSERT_GE(v[a], lo[a] - margin[a] - 0.5 - slack) << a;
      ASSERT_LE(v[a], hi[a] + margin[a] + 0.5 + slack) << a;
    }
  }
}
