#pragma once
// Voxel operations on label maps: connected components, hole filling, thin-gap closing,
// morphology and resampling. All work on the voxel grid (6-connectivity unless stated) and keep
// the image's world frame.
#include <cstdint>
#include <functional>
#include <vector>

#include "prostasim/segmentation/volume.hpp"

namespace prostasim::segmentation {

// Connected components (6-connected) of the voxels where `member` is true.
struct Components {
  std::vector<std::int32_t> component_of_voxel;  // -1 outside, else component index
  std::vector<std::int64_t> sizes;               // voxels per component
  std::int64_t largest() const;                  // index of the largest, -1 when none
};
Components connected_components(const ImageGeometry& geometry, const std::vector<bool>& member);

struct KeepLargestReport {
  std::int64_t components_found = 0;
  std::int64_t components_dropped = 0;
  std::int64_t dropped_voxels = 0;
};
// Keeps the largest 6-connected component of `label`; dropped voxels become `replacement`
// (adipose: a stray fragment inside another organ then becomes that organ's hole, filled next).
KeepLargestReport keep_largest_component(LabelImage& image, std::int32_t label,
                                         std::int32_t replacement);

// Fills the holes of `label`: connected regions of `fillable` labels that cannot reach the
// image border without crossing `label` become `label`. Regions holding any other label (an
// enclosed organ) are left alone. Returns the voxels filled.
std::int64_t fill_holes(LabelImage& image, std::int32_t label,
                        const std::vector<std::int32_t>& fillable);

// Fills enclosed voids: components of `void_label` (e.g. 0) that do not touch the image border
// take their most common neighbouring label, except those whose most common neighbour is
// `keep_when_inside` (a closed rectal lumen stays a lumen). Returns the voxels filled.
std::int64_t fill_enclosed_voids(LabelImage& image, std::int32_t void_label,
                                 std::int32_t keep_when_inside);

// Closes gaps of at most `max_gap_voxels` voxels of `gap_label` (adipose) lying between two
// voxels of other non-zero labels along an axis: the gap takes the label of one side. Thin
// layers of surrounding tissue between organs leave slivers and voids when meshed.
std::int64_t close_thin_gaps(LabelImage& image, std::int32_t gap_label, int max_gap_voxels);

// Voxels of any non-zero label that are one voxel thin along an axis (both neighbours along it
// carry other non-zero labels) take a neighbour's label: the shared one, else the one that is
// not `surrounding` (so no one-voxel layer of surrounding tissue opens between organs). Repeated
// until none is left (at most 6 passes). Staircase bumps and tapering wedges where curved organs
// meet; organs here are meant to be >= 4 voxels thick.
std::int64_t remove_one_voxel_spurs(LabelImage& image, std::int32_t surrounding);

// Morphological closing (dilate then erode) of one label with a ball of `radius_voxels`;
// the closing only claims voxels of `claimable_label` (so organs never eat each other).
std::int64_t close_label(LabelImage& image, std::int32_t label, int radius_voxels,
                         std::int32_t claimable_label);

// Majority (mode) filter over the 3x3x3 neighbourhood, for `iterations`; voxels whose label is in
// `frozen` are never changed and never spread. Smooths staircase boundaries.
void majority_smooth(LabelImage& image, int iterations, const std::vector<std::int32_t>& frozen);

// Nearest-label resampling onto an isotropic grid of `spacing_mm`, with voxel axes along the
// input's (normalised) axes: the world frame (orientation, obliquity) is kept exactly. Per axis
// the grid has as many whole voxels as fit in the input's extent, centred on it, so its outer
// voxel faces lie within the input's (less than one new voxel short in all; an extent that is a
// whole number of new voxels is covered exactly).
LabelImage resample_isotropic(const LabelImage& image, double spacing_mm);

// The image re-framed to voxel index range [first, last] of the input grid (may reach outside it:
// new voxels get `fill`); the world frame is shifted so every kept voxel keeps its world position.
LabelImage reframe(const LabelImage& image, const std::array<std::int64_t, 3>& first,
                   const std::array<std::int64_t, 3>& last, std::int32_t fill);

// Voxel-index bounding box of the voxels where `member` is true; false when there are none.
bool bounding_box(const ImageGeometry& geometry, const std::vector<bool>& member,
                  std::array<std::int64_t, 3>& first, std::array<std::int64_t, 3>& last);

}  // namespace prostasim::segmentation
