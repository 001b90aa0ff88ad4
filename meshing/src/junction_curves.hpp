#pragma once
// Curves of a labelled voxel array where three or more labels meet (the outside, label 0 and the
// padding beyond the array, counts as one), for CGAL Mesh_3 to protect as 1-D features.
// Why our own: CGAL 5.5.1 (Debian 12) has Mesh_domain_with_polyline_features_3 and
// polylines_to_protect, but the latter only finds curves on the image's bounding box; the
// detection of curves inside the image (Detect_features_in_image) came with CGAL 5.6.
#include <array>
#include <vector>

#include "cgal_labelled_mesher.hpp"

namespace prostasim::meshing::detail {

using Polyline = std::vector<std::array<double, 3>>;

// Polylines in the scaled voxel frame (voxel (i, j, k) at (i*sx, j*sy, k*sz)). A curve is traced
// through the 2x2 voxel squares whose four voxels hold three or more labels (the square's centre,
// a corner of the voxel staircase), joined cube by cube, then merged and split into polylines by
// CGAL (polylines_to_protect: at nodes where curves meet, at acute angles). Pieces between two
// nodes shorter than `min_length_mm` are contracted into one node and loose ends or loops
// shorter than it dropped (voxel noise would otherwise give protecting balls far smaller than
// the facets); each polyline is smoothed (`smoothing_iterations` Laplacian steps, ends fixed),
// which keeps it within about half a voxel of the staircase corners.
std::vector<Polyline> junction_polylines(const LabelledVoxels& image, double min_length_mm,
                                         int smoothing_iterations = 10);

}  // namespace prostasim::meshing::detail
