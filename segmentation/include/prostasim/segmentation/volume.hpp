#pragma once
// A 3-D voxel volume with its world frame. Voxel (i, j, k) is stored at i + nx*(j + ny*k)
// (x fastest, as NIfTI and CGAL's image both store it). World coordinates are millimetres in
// the NIfTI RAS+ convention; voxel_to_world maps the voxel *centre* indices to world.
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/LU>  // determinant() in voxel_volume_mm3

namespace prostasim::segmentation {

struct ImageGeometry {
  std::array<std::int64_t, 3> dims{0, 0, 0};
  std::array<double, 3> spacing_mm{1.0, 1.0, 1.0};
  Eigen::Matrix4d voxel_to_world = Eigen::Matrix4d::Identity();  // RAS mm, homogeneous

  std::int64_t voxel_count() const { return dims[0] * dims[1] * dims[2]; }
  std::int64_t index(std::int64_t i, std::int64_t j, std::int64_t k) const {
    return i + dims[0] * (j + dims[1] * k);
  }
  Eigen::Vector3d world_point(double i, double j, double k) const {
    return (voxel_to_world * Eigen::Vector4d(i, j, k, 1.0)).head<3>();
  }
  double voxel_volume_mm3() const {
    return std::abs(voxel_to_world.topLeftCorner<3, 3>().determinant());
  }
};

template <typename T>
struct Volume {
  ImageGeometry geometry;
  std::vector<T> voxels;

  T& at(std::int64_t i, std::int64_t j, std::int64_t k) { return voxels[geometry.index(i, j, k)]; }
  const T& at(std::int64_t i, std::int64_t j, std::int64_t k) const {
    return voxels[geometry.index(i, j, k)];
  }
};

using LabelImage = Volume<std::int32_t>;
using IntensityImage = Volume<float>;

}  // namespace prostasim::segmentation
