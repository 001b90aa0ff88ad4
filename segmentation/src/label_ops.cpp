#include "prostasim/segmentation/label_ops.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::segmentation {
namespace {

constexpr int face_offsets[6][3] = {{-1, 0, 0}, {1, 0, 0}, {0, -1, 0},
                                    {0, 1, 0},  {0, 0, -1}, {0, 0, 1}};

// Calls visit(neighbour_index) for the 6 face neighbours inside the grid; returns true when the
// voxel lies on the grid border.
template <typename Visit>
bool for_face_neighbours(const ImageGeometry& g, std::int64_t i, std::int64_t j, std::int64_t k,
                         Visit&& visit) {
  bool on_border = false;
  for (const auto& o : face_offsets) {
    const std::int64_t ni = i + o[0], nj = j + o[1], nk = k + o[2];
    if (ni < 0 || nj < 0 || nk < 0 || ni >= g.dims[0] || nj >= g.dims[1] || nk >= g.dims[2]) {
      on_border = true;
      continue;
    }
    visit(g.index(ni, nj, nk));
  }
  return on_border;
}

void index_to_ijk(const ImageGeometry& g, std::int64_t v, std::int64_t& i, std::int64_t& j,
                  std::int64_t& k) {
  i = v % g.dims[0];
  j = (v / g.dims[0]) % g.dims[1];
  k = v / (g.dims[0] * g.dims[1]);
}

std::vector<bool> mask_of(const LabelImage& image, std::int32_t label) {
  std::vector<bool> mask(image.voxels.size());
  for (std::size_t v = 0; v < mask.size(); ++v) mask[v] = image.voxels[v] == label;
  return mask;
}

std::vector<bool> mask_of_any(const LabelImage& image, const std::vector<std::int32_t>& labels) {
  std::vector<bool> mask(image.voxels.size());
  for (std::size_t v = 0; v < mask.size(); ++v)
    mask[v] = std::find(labels.begin(), labels.end(), image.voxels[v]) != labels.end();
  return mask;
}

std::vector<std::array<int, 3>> ball_offsets(int radius) {
  std::vector<std::array<int, 3>> offsets;
  for (int dk = -radius; dk <= radius; ++dk)
    for (int dj = -radius; dj <= radius; ++dj)
      for (int di = -radius; di <= radius; ++di)
        if (di * di + dj * dj + dk * dk <= radius * radius) offsets.push_back({di, dj, dk});
  return offsets;
}

}  // namespace

std::int64_t Components::largest() const {
  if (sizes.empty()) return -1;
  return std::max_element(sizes.begin(), sizes.end()) - sizes.begin();
}

Components connected_components(const ImageGeometry& geometry, const std::vector<bool>& member) {
  Components result;
  const std::int64_t n = geometry.voxel_count();
  result.component_of_voxel.assign(static_cast<std::size_t>(n), -1);
  std::vector<std::int64_t> stack;
  for (std::int64_t seed = 0; seed < n; ++seed) {
    if (!member[seed] || result.component_of_voxel[seed] >= 0) continue;
    const auto id = static_cast<std::int32_t>(result.sizes.size());
    std::int64_t size = 0;
    stack.push_back(seed);
    result.component_of_voxel[seed] = id;
    while (!stack.empty()) {
      const std::int64_t v = stack.back();
      stack.pop_back();
      ++size;
      std::int64_t i, j, k;
      index_to_ijk(geometry, v, i, j, k);
      for_face_neighbours(geometry, i, j, k, [&](std::int64_t nv) {
        if (member[nv] && result.component_of_voxel[nv] < 0) {
          result.component_of_voxel[nv] = id;
          stack.push_back(nv);
        }
      });
    }
    result.sizes.push_back(size);
  }
  return result;
}

KeepLargestReport keep_largest_component(LabelImage& image, std::int32_t label,
                                         std::int32_t replacement) {
  KeepLargestReport report;
  const Components components = connected_components(image.geometry, mask_of(image, label));
  report.components_found = static_cast<std::int64_t>(components.sizes.size());
  if (report.components_found <= 1) return report;
  const std::int64_t keep = components.largest();
  for (std::size_t v = 0; v < image.voxels.size(); ++v) {
    const std::int32_t c = components.component_of_voxel[v];
    if (c >= 0 && c != keep) {
      image.voxels[v] = replacement;
      ++report.dropped_voxels;
    }
  }
  report.components_dropped = report.components_found - 1;
  return report;
}

std::int64_t fill_holes(LabelImage& image, std::int32_t label,
                        const std::vector<std::int32_t>& fillable) {
  const ImageGeometry& g = image.geometry;
  const Components regions = connected_components(g, mask_of_any(image, fillable));
  // A region is a hole when it never touches the border and every voxel next to it is `label`.
  std::vector<bool> is_hole(regions.sizes.size(), true);
  for (std::int64_t v = 0; v < g.voxel_count(); ++v) {
    const std::int32_t c = regions.component_of_voxel[v];
    if (c < 0 || !is_hole[c]) continue;
    std::int64_t i, j, k;
    index_to_ijk(g, v, i, j, k);
    const bool border = for_face_neighbours(g, i, j, k, [&](std::int64_t nv) {
      if (regions.component_of_voxel[nv] < 0 && image.voxels[nv] != label) is_hole[c] = false;
    });
    if (border) is_hole[c] = false;
  }
  std::int64_t filled = 0;
  for (std::int64_t v = 0; v < g.voxel_count(); ++v) {
    const std::int32_t c = regions.component_of_voxel[v];
    if (c >= 0 && is_hole[c]) {
      image.voxels[v] = label;
      ++filled;
    }
  }
  return filled;
}

std::int64_t fill_enclosed_voids(LabelImage& image, std::int32_t void_label,
                                 std::int32_t keep_when_inside) {
  const ImageGeometry& g = image.geometry;
  const Components voids = connected_components(g, mask_of(image, void_label));
  std::vector<bool> touches_border(voids.sizes.size(), false);
  std::vector<std::map<std::int32_t, std::int64_t>> neighbours(voids.sizes.size());
  for (std::int64_t v = 0; v < g.voxel_count(); ++v) {
    const std::int32_t c = voids.component_of_voxel[v];
    if (c < 0) continue;
    std::int64_t i, j, k;
    index_to_ijk(g, v, i, j, k);
    const bool border = for_face_neighbours(g, i, j, k, [&](std::int64_t nv) {
      if (voids.component_of_voxel[nv] < 0) ++neighbours[c][image.voxels[nv]];
    });
    if (border) touches_border[c] = true;
  }
  std::vector<std::int32_t> new_label(voids.sizes.size(), void_label);
  for (std::size_t c = 0; c < voids.sizes.size(); ++c) {
    if (touches_border[c] || neighbours[c].empty()) continue;
    const auto most = std::max_element(
        neighbours[c].begin(), neighbours[c].end(),
        [](const auto& a, const auto& b) { return a.second < b.second; });
    if (most->first != keep_when_inside) new_label[c] = most->first;
  }
  std::int64_t filled = 0;
  for (std::int64_t v = 0; v < g.voxel_count(); ++v) {
    const std::int32_t c = voids.component_of_voxel[v];
    if (c >= 0 && new_label[c] != void_label) {
      image.voxels[v] = new_label[c];
      ++filled;
    }
  }
  return filled;
}

std::int64_t close_thin_gaps(LabelImage& image, std::int32_t gap_label, int max_gap_voxels) {
  const ImageGeometry& g = image.geometry;
  std::int64_t closed = 0;
  const std::int64_t strides[3] = {1, g.dims[0], g.dims[0] * g.dims[1]};
  for (int axis = 0; axis < 3; ++axis) {
    const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
    const std::int64_t length = g.dims[axis];
    for (std::int64_t u = 0; u < g.dims[a1]; ++u) {
      for (std::int64_t w = 0; w < g.dims[a2]; ++w) {
        const std::int64_t base = u * strides[a1] + w * strides[a2];
        std::int64_t t = 0;
        while (t < length) {
          if (image.voxels[base + t * strides[axis]] != gap_label) {
            ++t;
            continue;
          }
          std::int64_t end = t;
          while (end < length && image.voxels[base + end * strides[axis]] == gap_label) ++end;
          const std::int64_t run = end - t;
          if (t > 0 && end < length && run <= max_gap_voxels) {
            const std::int32_t before = image.voxels[base + (t - 1) * strides[axis]];
            const std::int32_t after = image.voxels[base + end * strides[axis]];
            if (before != 0 && after != 0) {
              for (std::int64_t s = t; s < end; ++s) {
                // Split the gap between both sides (the first half to the first side).
                image.voxels[base + s * strides[axis]] = (s - t) < (run + 1) / 2 ? before : after;
                ++closed;
              }
            }
          }
          t = end;
        }
      }
    }
  }
  return closed;
}

std::int64_t remove_one_voxel_spurs(LabelImage& image, std::int32_t surrounding) {
  const ImageGeometry& g = image.geometry;
  const std::int64_t strides[3] = {1, g.dims[0], g.dims[0] * g.dims[1]};
  std::int64_t changed_total = 0;
  for (int pass = 0; pass < 6; ++pass) {
    std::int64_t changed = 0;
    for (std::int64_t k = 1; k + 1 < g.dims[2]; ++k)
      for (std::int64_t j = 1; j + 1 < g.dims[1]; ++j)
        for (std::int64_t i = 1; i + 1 < g.dims[0]; ++i) {
          const std::int64_t v = g.index(i, j, k);
          const std::int32_t label = image.voxels[v];
          if (label == 0) continue;
          bool thin = false;
          for (int axis = 0; axis < 3 && !thin; ++axis) {
            const std::int32_t before = image.voxels[v - strides[axis]];
            const std::int32_t after = image.voxels[v + strides[axis]];
            thin = before != label && after != label && before != 0 && after != 0;
          }
          if (!thin) continue;
          // The most common other label among the 6 face neighbours; on a tie an organ wins
          // over surrounding tissue (which would open a one-voxel gap between organs).
          std::map<std::int32_t, int> votes;
          for (int axis = 0; axis < 3; ++axis)
            for (const std::int64_t w : {v - strides[axis], v + strides[axis]})
              if (image.voxels[w] != label && image.voxels[w] != 0) ++votes[image.voxels[w]];
          std::int32_t best = label;
          int best_votes = 0;
          for (const auto& [candidate, n] : votes)
            if (n > best_votes || (n == best_votes && best == surrounding)) {
              best = candidate;
              best_votes = n;
            }
          image.voxels[v] = best;
          ++changed;
        }
    changed_total += changed;
    if (changed == 0) break;
  }
  return changed_total;
}

std::int64_t close_label(LabelImage& image, std::int32_t label, int radius_voxels,
                         std::int32_t claimable_label) {
  if (radius_voxels <= 0) return 0;
  const ImageGeometry& g = image.geometry;
  const auto offsets = ball_offsets(radius_voxels);
  const std::vector<bool> original = mask_of(image, label);
  std::vector<bool> dilated = original;
  for (std::int64_t k = 0; k < g.dims[2]; ++k)
    for (std::int64_t j = 0; j < g.dims[1]; ++j)
      for (std::int64_t i = 0; i < g.dims[0]; ++i) {
        if (!original[g.index(i, j, k)]) continue;
        for (const auto& o : offsets) {
          const std::int64_t ni = i + o[0], nj = j + o[1], nk = k + o[2];
          if (ni < 0 || nj < 0 || nk < 0 || ni >= g.dims[0] || nj >= g.dims[1] || nk >= g.dims[2])
            continue;
          dilated[g.index(ni, nj, nk)] = true;
        }
      }
  std::int64_t claimed = 0;
  for (std::int64_t k = 0; k < g.dims[2]; ++k)
    for (std::int64_t j = 0; j < g.dims[1]; ++j)
      for (std::int64_t i = 0; i < g.dims[0]; ++i) {
        const std::int64_t v = g.index(i, j, k);
        if (!dilated[v] || original[v] || image.voxels[v] != claimable_label) continue;
        bool eroded_away = false;
        for (const auto& o : offsets) {
          const std::int64_t ni = i + o[0], nj = j + o[1], nk = k + o[2];
          if (ni < 0 || nj < 0 || nk < 0 || ni >= g.dims[0] || nj >= g.dims[1] || nk >= g.dims[2])
            continue;  // outside the grid counts as inside the dilation
          if (!dilated[g.index(ni, nj, nk)]) {
            eroded_away = true;
            break;
          }
        }
        if (!eroded_away) {
          image.voxels[v] = label;
          ++claimed;
        }
      }
  return claimed;
}

void majority_smooth(LabelImage& image, int iterations, const std::vector<std::int32_t>& frozen) {
  const ImageGeometry& g = image.geometry;
  auto is_frozen = [&](std::int32_t l) {
    return std::find(frozen.begin(), frozen.end(), l) != frozen.end();
  };
  for (int it = 0; it < iterations; ++it) {
    std::vector<std::int32_t> next = image.voxels;
    std::map<std::int32_t, int> counts;
    for (std::int64_t k = 1; k + 1 < g.dims[2]; ++k)
      for (std::int64_t j = 1; j + 1 < g.dims[1]; ++j)
        for (std::int64_t i = 1; i + 1 < g.dims[0]; ++i) {
          const std::int64_t v = g.index(i, j, k);
          const std::int32_t current = image.voxels[v];
          if (is_frozen(current)) continue;
          counts.clear();
          bool uniform = true;
          for (int dk = -1; dk <= 1; ++dk)
            for (int dj = -1; dj <= 1; ++dj)
              for (int di = -1; di <= 1; ++di) {
                const std::int32_t l = image.voxels[g.index(i + di, j + dj, k + dk)];
                if (l != current) uniform = false;
                if (!is_frozen(l)) ++counts[l];
              }
          if (uniform) continue;
          std::int32_t best = current;
          int best_count = counts[current];
          for (const auto& [l, c] : counts)
            if (c > best_count) {
              best = l;
              best_count = c;
            }
          next[v] = best;
        }
    image.voxels.swap(next);
  }
}

LabelImage resample_isotropic(const LabelImage& image, double spacing_mm) {
  PROSTASIM_CHECK(spacing_mm > 0 && std::isfinite(spacing_mm), pipeline::UsageError,
                  fmt::format("resampling spacing {} mm must be positive", spacing_mm));
  const ImageGeometry& g = image.geometry;
  const Eigen::Matrix3d linear = g.voxel_to_world.topLeftCorner<3, 3>();
  LabelImage out;
  std::array<double, 3> step{};   // new voxel step in old index units, per axis
  std::array<double, 3> start{};  // old index coordinate of new voxel 0's centre
  Eigen::Matrix3d new_linear;
  for (int a = 0; a < 3; ++a) {
    const double old_spacing = linear.col(a).norm();
    const double extent = g.dims[a] * old_spacing;
    // Why the whole voxels that fit (not the nearest count): the new grid's outer voxel faces
    // stay within the input's, so nothing meshed from it reaches beyond the input's world box
    // (34 slices of 10 mm rounded to 112 voxels of 3.047 mm reached 0.62 mm beyond each end).
    // The 1e-6 keeps an extent that is a whole number of new voxels (up to float noise) whole.
    out.geometry.dims[a] = std::max<std::int64_t>(
        1, static_cast<std::int64_t>(std::floor(extent / spacing_mm + 1e-6)));
    step[a] = spacing_mm / old_spacing;
    // Centre the new grid on the old one's extent (the margin left is under one new voxel).
    start[a] = -0.5 + (extent - out.geometry.dims[a] * spacing_mm) / (2 * old_spacing) + 0.5 * step[a];
    new_linear.col(a) = linear.col(a) / old_spacing * spacing_mm;
    out.geometry.spacing_mm[a] = spacing_mm;
  }
  out.geometry.voxel_to_world = Eigen::Matrix4d::Identity();
  out.geometry.voxel_to_world.topLeftCorner<3, 3>() = new_linear;
  out.geometry.voxel_to_world.topRightCorner<3, 1>() = g.world_point(start[0], start[1], start[2]);
  const ImageGeometry& o = out.geometry;
  out.voxels.resize(static_cast<std::size_t>(o.voxel_count()));
  std::vector<std::int64_t> source[3];
  for (int a = 0; a < 3; ++a) {
    source[a].resize(static_cast<std::size_t>(o.dims[a]));
    for (std::int64_t n = 0; n < o.dims[a]; ++n)
      source[a][n] = std::clamp<std::int64_t>(std::llround(start[a] + n * step[a]), 0, g.dims[a] - 1);
  }
  for (std::int64_t k = 0; k < o.dims[2]; ++k)
    for (std::int64_t j = 0; j < o.dims[1]; ++j)
      for (std::int64_t i = 0; i < o.dims[0]; ++i)
        out.voxels[o.index(i, j, k)] = image.at(source[0][i], source[1][j], source[2][k]);
  return out;
}

LabelImage reframe(const LabelImage& image, const std::array<std::int64_t, 3>& first,
                   const std::array<std::int64_t, 3>& last, std::int32_t fill) {
  const ImageGeometry& g = image.geometry;
  LabelImage out;
  out.geometry = g;
  for (int a = 0; a < 3; ++a) {
    PROSTASIM_CHECK(last[a] >= first[a], pipeline::InternalError, "reframe: empty index range");
    out.geometry.dims[a] = last[a] - first[a] + 1;
  }
  out.geometry.voxel_to_world.topRightCorner<3, 1>() =
      g.world_point(static_cast<double>(first[0]), static_cast<double>(first[1]),
                    static_cast<double>(first[2]));
  const ImageGeometry& o = out.geometry;
  out.voxels.assign(static_cast<std::size_t>(o.voxel_count()), fill);
  for (std::int64_t k = 0; k < o.dims[2]; ++k) {
    const std::int64_t sk = k + first[2];
    if (sk < 0 || sk >= g.dims[2]) continue;
    for (std::int64_t j = 0; j < o.dims[1]; ++j) {
      const std::int64_t sj = j + first[1];
      if (sj < 0 || sj >= g.dims[1]) continue;
      for (std::int64_t i = 0; i < o.dims[0]; ++i) {
        const std::int64_t si = i + first[0];
        if (si < 0 || si >= g.dims[0]) continue;
        out.voxels[o.index(i, j, k)] = image.at(si, sj, sk);
      }
    }
  }
  return out;
}

bool bounding_box(const ImageGeometry& geometry, const std::vector<bool>& member,
                  std::array<std::int64_t, 3>& first, std::array<std::int64_t, 3>& last) {
  bool any = false;
  for (std::int64_t k = 0; k < geometry.dims[2]; ++k)
    for (std::int64_t j = 0; j < geometry.dims[1]; ++j)
      for (std::int64_t i = 0; i < geometry.dims[0]; ++i) {
        if (!member[geometry.index(i, j, k)]) continue;
        const std::int64_t ijk[3] = {i, j, k};
        for (int a = 0; a < 3; ++a) {
          if (!any || ijk[a] < first[a]) first[a] = ijk[a];
          if (!any || ijk[a] > last[a]) last[a] = ijk[a];
        }
        if (!any) {
          for (int a = 0; a < 3; ++a) first[a] = last[a] = ijk[a];
          any = true;
        }
      }
  return any;
}

}  // namespace prostasim::segmentation
