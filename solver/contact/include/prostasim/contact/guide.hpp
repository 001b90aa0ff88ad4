#pragma once
// The needle guide: a rigid cylinder with a hemispherical tip, moved by a prescribed trajectory.
// Its shape is a signed distance (negative inside), so contact with tissue points is one scalar
// gap per point with the distance gradient as contact normal.
//
// The cylinder extends without end behind its base: the guide leaves the body through the
// rectal opening into the insertion device, so nothing can slip around its back end.
#include <filesystem>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace prostasim::contact {

struct GuideGeometry {
  double radius_mm = 7.0;
  double length_mm = 60.0;                          // base to tip apex
  Eigen::Vector3d tip_mm = Eigen::Vector3d::Zero();  // the apex of the hemispherical tip
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();   // unit, from the base toward the tip

  Eigen::Vector3d base_mm() const { return tip_mm - length_mm * axis; }
  // Centre of the hemisphere.
  Eigen::Vector3d tip_centre_mm() const { return tip_mm - radius_mm * axis; }
  // Throws InputError (naming `what`) on a non-positive radius, a length below the radius or a
  // zero axis; normalises the axis.
  void validate(const std::string& what);
};

struct GuideDistance {
  double signed_distance_mm = 0.0;  // > 0 outside the guide, < 0 inside
  Eigen::Vector3d normal = Eigen::Vector3d::UnitX();  // unit gradient: out of the guide
};

// Signed distance of `point` to the guide translated by `offset_mm`.
GuideDistance guide_signed_distance(const GuideGeometry& guide, const Eigen::Vector3d& offset_mm,
                                    const Eigen::Vector3d& point);

// Guide displacement along its travel direction over time: a ramp at constant speed to a
// distance, then held (the study's 5 mm at 0.5 mm/s), or piecewise linear samples from a file.
class GuideTrajectory {
 public:
  static GuideTrajectory ramp(double distance_mm, double speed_mm_s, double start_time_s = 0.0);
  // Samples (time_s, displacement_mm); time strictly increasing, finite. Throws InputError
  // naming `source` and the sample.
  static GuideTrajectory from_samples(std::vector<double> time_s, std::vector<double> displacement_mm,
                                      const std::string& source);
  // CSV with columns time_s, displacement_mm (CsvTable); InputError naming file and line.
  static GuideTrajectory read_csv(const std::filesystem::path& path);

  // Piecewise linear; before the first sample its value, after the last one held.
  double displacement_mm(double time_s) const;
  // The time at which the trajectory stops changing.
  double end_time_s() const { return time_s_.back(); }
  double max_abs_displacement_mm() const;
  const std::vector<double>& times() const { return time_s_; }
  const std::vector<double>& displacements() const { return displacement_mm_; }

 private:
  std::vector<double> time_s_;
  std::vector<double> displacement_mm_;
};

}  // namespace prostasim::contact
