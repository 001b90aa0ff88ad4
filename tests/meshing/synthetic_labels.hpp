#pragma once
// Small in-memory label maps with known geometry for the meshing tests.
#include <cmath>

#include <Eigen/Geometry>

#include "canonical_organs.hpp"
#include "prostasim/segmentation/organ_table.hpp"
#include "prostasim/segmentation/volume.hpp"

namespace prostasim::testing {

// A coarse pelvis in a box of 100 x 96 x 80 mm: adipose filling the box, a prostate sphere,
// a bladder sphere above it, a rectal-wall tube behind the prostate running through the whole box
// along k with a label-0 lumen inside, a pubic-bone block in front and a spine block at the back.
// Labels are set from the body position of each voxel centre (mm from the box corner), so the
// voxel size changes only the sampling. `voxel_to_world` maps voxel indices to world; by default
// a plain diagonal scaling.
// With tube_through_box false the rectal tube stops 6 mm short of the top and bottom faces.
inline segmentation::LabelImage synthetic_pelvis(double voxel_mm = 2.0,
                                   const Eigen::Matrix4d* voxel_to_world = nullptr,
                                   bool tube_through_box = true) {
  segmentation::LabelImage image;
  const double size[3] = {100, 96, 80};
  auto& g = image.geometry;
  for (int a = 0; a < 3; ++a) g.dims[a] = static_cast<std::int64_t>(std::lround(size[a] / voxel_mm));
  g.spacing_mm = {voxel_mm, voxel_mm, voxel_mm};
  g.voxel_to_world = Eigen::Matrix4d::Identity();
  for (int a = 0; a < 3; ++a) g.voxel_to_world(a, a) = voxel_mm;
  if (voxel_to_world != nullptr) g.voxel_to_world = *voxel_to_world;
  image.voxels.assign(static_cast<std::size_t>(g.voxel_count()), 1);
  for (std::int64_t k = 0; k < g.dims[2]; ++k)
    for (std::int64_t j = 0; j < g.dims[1]; ++j)
      for (std::int64_t i = 0; i < g.dims[0]; ++i) {
        const Eigen::Vector3d p((i + 0.5) * voxel_mm, (j + 0.5) * voxel_mm, (k + 0.5) * voxel_mm);
        int label = 1;
        // Gaps between organs are at least 5 mm: thinner layers than the facet size come out
        // pinched (non-manifold), as the stage would then report.
        const Eigen::Vector3d prostate(50, 38, 35);
        const Eigen::Vector3d bladder(50, 38, 62);
        const bool in_tube_span = tube_through_box || (p.z() > 6 && p.z() < 74);
        const double tube = in_tube_span ? std::hypot(p.x() - 50, p.y() - 70) : 1e9;
        if ((p - prostate).norm() < 15) label = 2;
        else if ((p - bladder).norm() < 15) label = 3;
        else if (tube < 7) label = 0;                     // rectal lumen (a hole through the body)
        else if (tube < 12) label = 4;                    // rectal wall
        else if (p.y() < 18 && p.y() > 4 && std::abs(p.x() - 50) < 28 && p.z() > 20 && p.z() < 45)
          label = 5;                                      // pubic bone block
        else if (p.y() > 88 && std::abs(p.x() - 50) < 15 && p.z() > 10 && p.z() < 70)
          label = 6;                                      // spine slab at the back face
        image.at(i, j, k) = label;
      }
  return image;
}

// A rotation about the axis (1, 1, 0) by `degrees`, times the voxel scaling, plus an offset;
// with `mirror` the first voxel axis is reversed (negative determinant, as in LPS-ordered files).
inline Eigen::Matrix4d oblique_affine(double voxel_mm, double degrees, bool mirror) {
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(degrees * M_PI / 180.0, Eigen::Vector3d(1, 1, 0).normalized())
          .toRotationMatrix();
  Eigen::Matrix3d scale = Eigen::Matrix3d::Identity() * voxel_mm;
  if (mirror) scale(0, 0) = -voxel_mm;
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotation * scale;
  m.topRightCorner<3, 1>() = Eigen::Vector3d(-40.5, 17.25, -102.0);
  return m;
}

}  // namespace prostasim::testing
