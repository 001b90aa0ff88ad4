#pragma once
// Which isotropic spacing the segment stage resamples to, and why.
#include <string>

#include "prostasim/segmentation/volume.hpp"

namespace prostasim::segmentation {

struct SpacingChoice {
  double spacing_mm = 0;  // 0: keep the input grid
  std::string reason;     // one line for the log and segmentation.json
};

// `option` is "auto", "0" or a spacing in mm (0, 10]. "auto" resamples only markedly anisotropic
// voxels (largest/smallest spacing > 1.5), to max(smallest spacing, 1 mm): thin slices keep their
// in-plane detail while the mesher gets cubes; near-isotropic inputs keep their own grid so
// labels are not moved. A malformed option is a UsageError naming --spacing.
SpacingChoice choose_isotropic_spacing(const std::string& option, const ImageGeometry& geometry);

}  // namespace prostasim::segmentation
