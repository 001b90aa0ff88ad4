#pragma once
// A parametric synthetic male pelvis (prostasim-phantom): labels, an MR-like image, the eight
// prostate surface markers and the derived geometry later stages take their defaults from.
//
// World frame: RAS+ millimetres as NIfTI defines it (+x toward the patient's right, +y anterior,
// +z superior); the box is axis-aligned and centred on the origin. The anatomy is built in an
// "anatomical frame" and rotated by pelvic_tilt_deg about the x axis through the prostate centre.
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/segmentation/volume.hpp"

namespace prostasim::segmentation {

struct PhantomParameters {
  std::uint64_t seed = 1;
  std::array<double, 3> box_size_mm{120.0, 120.0, 100.0};  // x (L-R), y (P-A), z (I-S)
  double spacing_mm = 1.0;                                   // isotropic voxel size

  // Patient variety.
  double scale = 1.0;                    // every organ size and offset about the prostate centre
  double pelvic_tilt_deg = 0.0;          // rotation of the anatomy about x (positive: nose up)
  std::array<double, 3> prostate_size_mm{40.0, 30.0, 35.0};  // full widths x, y, z
  double prostate_apex_taper = 0.15;     // narrower toward the (inferior) apex
  double shape_irregularity = 0.05;      // seeded smooth radial perturbation (fraction of radius)
  std::array<double, 3> bladder_size_mm{60.0, 48.0, 40.0};
  double rectal_lumen_diameter_mm = 22.0;
  double rectal_wall_thickness_mm = 4.5;
  double prostate_rectum_overlap_mm = 2.5;  // how far the rectal wall presses into the prostate

  // MR-like image (T2-weighted-like contrasts, arbitrary units).
  double noise_sigma = 30.0;           // Rician noise: sigma of each Gaussian channel
  double bias_field_amplitude = 0.10;  // smooth multiplicative field, 1 +- amplitude
  double psf_sigma_mm = 0.5;           // Gaussian point spread (partial volume at boundaries)
  std::map<std::string, double> intensity{{"outside", 0.0},    {"adipose", 750.0},
                                          {"prostate", 450.0}, {"bladder", 1000.0},
                                          {"rectal_wall", 250.0}, {"pubic_bone", 150.0},
                                          {"spine", 150.0}};

  // Reads known keys from JSON (unknown keys are a UsageError naming them).
  static PhantomParameters from_json(const nlohmann::json& json, const std::string& source);
  nlohmann::json to_json() const;
};

struct PhantomMarker {
  int id = 0;
  Eigen::Vector3d position_mm;
  std::string where;  // "posterior right", ...
};

struct PhantomGeometry {
  Eigen::Vector3d prostate_centre_mm;
  Eigen::Vector3d prostate_semi_axes_mm;   // before the rectal cut, anatomical frame
  Eigen::Vector3d bladder_centre_mm;
  Eigen::Vector3d pubic_bone_centre_mm;
  Eigen::Vector3d spine_centre_mm;
  Eigen::Vector3d rectal_axis_point_mm;    // on the lumen axis, at the prostate's level
  Eigen::Vector3d rectal_axis_direction;   // unit, pointing superior; the lumen opens inferiorly
  double rectal_lumen_radius_mm = 0;
  double rectal_wall_thickness_mm = 0;
  double rectal_top_z_mm = 0;              // anatomical-frame z of the rectum's closed end
  std::array<double, 3> box_min_mm{}, box_max_mm{};
  // One interior point per organ (the seeds an intensity segmentation starts from).
  std::map<std::string, Eigen::Vector3d> seed_points_mm;
};

struct Phantom {
  LabelImage labels;     // canonical ids (data/organs.csv); 0 = outside and rectal lumen
  IntensityImage mr;
  PhantomGeometry geometry;
  std::vector<PhantomMarker> markers;
  std::int64_t thin_gap_voxels_closed = 0;
  std::int64_t spur_voxels_removed = 0;
  nlohmann::json description() const;  // parameters + geometry + markers (phantom.json)
  PhantomParameters parameters;
};

// Canonical ids by organ name, as data/organs.csv defines them.
using OrganIds = std::map<std::string, int>;

// Deterministic for given parameters (seed included). Throws UsageError on out-of-range values.
Phantom generate_phantom(const PhantomParameters& parameters, const OrganIds& organ_ids);

nlohmann::json to_json(const Eigen::Vector3d& v);
Eigen::Vector3d vector3_from_json(const nlohmann::json& j, const std::string& what);

}  // namespace prostasim::segmentation
