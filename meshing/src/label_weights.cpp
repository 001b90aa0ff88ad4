// Stalling-style weights for a labelled image (what CGAL's generate_label_weights computes with
// ITK, which Debian's CGAL build does not pull in): per label, a Gaussian-blurred 0/255
// indicator; the weight of a voxel is the largest blurred indicator. CGAL's weighted labelled
// domain interpolates with them, so organ boundaries follow a smooth surface between voxel
// centres instead of the voxel staircase.
#include <algorithm>
#include <cmath>
#include <set>

#include "cgal_labelled_mesher.hpp"

namespace prostasim::meshing::detail {
namespace {

std::vector<float> gaussian_kernel(double sigma_voxels) {
  const int radius = std::max(1, static_cast<int>(std::ceil(3.0 * sigma_voxels)));
  std::vector<float> k(2 * radius + 1);
  double sum = 0;
  for (int i = -radius; i <= radius; ++i) {
    const double v = std::exp(-0.5 * (i / sigma_voxels) * (i / sigma_voxels));
    k[i + radius] = static_cast<float>(v);
    sum += v;
  }
  for (auto& v : k) v = static_cast<float>(v / sum);
  return k;
}

// Blurs `data` along one axis in place (clamped at the borders).
void blur_axis(std::vector<float>& data, const std::array<std::int64_t, 3>& dims, int axis,
               const std::vector<float>& kernel) {
  const int radius = static_cast<int>(kernel.size() / 2);
  const std::int64_t n = dims[axis];
  const std::int64_t stride = axis == 0 ? 1 : axis == 1 ? dims[0] : dims[0] * dims[1];
  const std::int64_t other1 = dims[(axis + 1) % 3], other2 = dims[(axis + 2) % 3];
  const std::int64_t stride1 = (axis + 1) % 3 == 0 ? 1 : (axis + 1) % 3 == 1 ? dims[0] : dims[0] * dims[1];
  const std::int64_t stride2 = (axis + 2) % 3 == 0 ? 1 : (axis + 2) % 3 == 1 ? dims[0] : dims[0] * dims[1];
  std::vector<float> line(static_cast<std::size_t>(n)), out(static_cast<std::size_t>(n));
  for (std::int64_t b = 0; b < other2; ++b)
    for (std::int64_t a = 0; a < other1; ++a) {
      const std::int64_t base = a * stride1 + b * stride2;
      for (std::int64_t i = 0; i < n; ++i) line[i] = data[base + i * stride];
      for (std::int64_t i = 0; i < n; ++i) {
        float sum = 0;
        for (int r = -radius; r <= radius; ++r) {
          const std::int64_t j = std::clamp<std::int64_t>(i + r, 0, n - 1);
          sum += kernel[r + radius] * line[j];
        }
        out[i] = sum;
      }
      for (std::int64_t i = 0; i < n; ++i) data[base + i * stride] = out[i];
    }
}

}  // namespace

std::vector<std::uint8_t> label_weights(const std::vector<std::uint8_t>& labels,
                                        const std::array<std::int64_t, 3>& dims,
                                        const std::array<double, 3>& spacing_mm,
                                        double sigma_mm) {
  const std::set<std::uint8_t> present(labels.begin(), labels.end());
  std::vector<float> best(labels.size(), 0.0f), indicator(labels.size());
  for (const std::uint8_t label : present) {
    for (std::size_t i = 0; i < labels.size(); ++i) indicator[i] = labels[i] == label ? 255.0f : 0.0f;
    for (int axis = 0; axis < 3; ++axis)
      blur_axis(indicator, dims, axis, gaussian_kernel(sigma_mm / spacing_mm[axis]));
    for (std::size_t i = 0; i < labels.size(); ++i) best[i] = std::max(best[i], indicator[i]);
  }
  std::vector<std::uint8_t> weights(labels.size());
  for (std::size_t i = 0; i < labels.size(); ++i)
    weights[i] = static_cast<std::uint8_t>(std::clamp(std::lround(best[i]), 0L, 255L));
  return weights;
}

}  // namespace prostasim::meshing::detail
