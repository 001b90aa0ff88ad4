#pragma once
// Automatic segmentation of an MR-like image (prostasim-segment, intensity path).
//
// Design: (1) 3x3x3 median filter against noise (keeps the 4-5 voxel rectal wall); (2) intensity
// classes initialised from the atlas' organ intensities, alternating nearest-mean classification,
// a smooth multiplicative bias field fitted (least squares, polynomial in log intensity) to the
// surrounding-tissue voxels, and re-estimated class means; (3) each organ is the 6-connected
// component of its class that holds its atlas seed point; the rectal lumen likewise becomes 0;
// (4) boundary voxels of a mixed intensity (partial volume) that fell into another non-tissue
// class join the organ next to them, up to 2 voxels deep; everything else is surrounding tissue. The caller then runs the label clean-up.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/segmentation/organ_table.hpp"
#include "prostasim/segmentation/volume.hpp"

namespace prostasim::segmentation {

// Seeds and intensity priors, as prostasim-phantom writes them into phantom.json
// (geometry.seed_points_mm, parameters.intensity).
struct IntensityAtlas {
  std::map<std::string, Eigen::Vector3d> seed_points_mm;  // organ name (and "rectal_lumen")
  std::map<std::string, double> intensity;                 // organ name (and "outside")
  static IntensityAtlas from_phantom_json(const nlohmann::json& json, const std::string& source);
};

struct IntensitySegmentationOptions {
  int median_radius_voxels = 1;
  int bias_polynomial_degree = 3;
  int iterations = 3;
};

struct IntensitySegmentationReport {
  std::map<std::string, double> class_means;  // per class (organs joined by '+')
  double bias_field_min = 1.0, bias_field_max = 1.0;
  std::map<std::string, std::int64_t> seed_component_voxels;
  std::int64_t boundary_voxels_claimed = 0;
  nlohmann::json to_json() const;
};

LabelImage segment_intensity_image(const IntensityImage& image, const OrganTable& organs,
                                   const IntensityAtlas& atlas,
                                   const IntensitySegmentationOptions& options,
                                   IntensitySegmentationReport& report);

// The intensity path of the segment stage: the image at `mr_path` segmented with the seeds and
// intensities of `phantom_json_path` (InputError naming it when missing); `report` gains
// `intensity_segmentation`.
LabelImage segment_mr_image(const std::filesystem::path& mr_path, const std::filesystem::path& phantom_json_path,
                            const OrganTable& organs, nlohmann::json& report);

}  // namespace prostasim::segmentation
