#include "prostasim/segmentation/spacing_choice.hpp"

#include <algorithm>
#include <stdexcept>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::segmentation {

SpacingChoice choose_isotropic_spacing(const std::string& option, const ImageGeometry& geometry) {
  const double smallest = *std::min_element(geometry.spacing_mm.begin(), geometry.spacing_mm.end());
  const double largest = *std::max_element(geometry.spacing_mm.begin(), geometry.spacing_mm.end());
  if (option == "auto") {
    if (largest / smallest > 1.5)
      return {std::max(smallest, 1.0),
              fmt::format("auto: anisotropy {:.2f} > 1.5, resampled to max(smallest spacing, 1 mm)",
                          largest / smallest)};
    return {0.0, "auto: voxels near isotropic, kept"};
  }
  double value = 0;
  try {
    std::size_t used = 0;
    value = std::stod(option, &used);
    if (used != option.size()) throw std::invalid_argument(option);
  } catch (const std::exception&) {
    throw pipeline::UsageError(fmt::format("--spacing {}: expected auto, 0 or a spacing in mm", option));
  }
  PROSTASIM_CHECK(value >= 0 && value <= 10, pipeline::UsageError,
                  fmt::format("--spacing {} mm is outside [0, 10]", value));
  return {value, value > 0 ? "requested" : "requested: no resampling"};
}

}  // namespace prostasim::segmentation
