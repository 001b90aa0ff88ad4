#pragma once
// The path cut by a bevel-tip needle (Webster et al. 2006, constant-curvature "unicycle" model)
// and the schedule that rotates the needle about its axis.
//
// The tip carries a frame: cutting direction t, bevel side b (the side the bevel pushes the tip
// to) and n = t x b, the normal of the bevel plane. Advancing by ds turns the frame about n by
// kappa_bevel_per_mm * ds, so in a fixed bevel plane the path is a circular arc of radius
// 1/kappa bending toward b. Rotating the needle by phi about t turns b (and the plane) by phi;
// phi = 180 deg reverses the curvature. kappa = 0 is a symmetric tip: straight cuts.
// Units: mm, rad (schedules in degrees, as files carry them).
#include <vector>

#include <Eigen/Dense>

namespace prostasim::needle {

// Needle rotation about its axis as a function of insertion depth or of time.
struct RotationKeyframe {
  double key = 0.0;        // depth_mm or time_s
  double angle_deg = 0.0;  // rotation about the needle axis, right-handed about the tip direction
};

class RotationSchedule {
 public:
  enum class Key { depth_mm, time_s };

  // No keyframes: no rotation. Keys must be finite, non-negative and non-decreasing; two equal
  // keys make a jump (an instantaneous rotation). Throws InputError otherwise.
  RotationSchedule() = default;
  RotationSchedule(Key key, std::vector<RotationKeyframe> keyframes);

  Key key() const { return key_; }
  const std::vector<RotationKeyframe>& keyframes() const { return keyframes_; }

  // Piecewise linear between keyframes, constant outside them; at a jump, the later value.
  double angle_rad_at(double key) const;

  // Keys of keyframes strictly inside (from, to), sorted.
  std::vector<double> breakpoints_between(double from, double to) const;

 private:
  Key key_ = Key::depth_mm;
  std::vector<RotationKeyframe> keyframes_;
};

// The location of a curvilinear position on the path.
struct PathPoint {
  double arc_length_mm = 0.0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d tangent = Eigen::Vector3d::UnitX();
};

class CutPath {
 public:
  // entry_point_mm: where the tip enters; cutting_direction: the needle axis there;
  // bevel_side_at_zero: the bevel side at needle angle 0 (made orthogonal to the direction);
  // kappa_bevel_per_mm: path curvature from the bevel, >= 0 (typical 0.001-0.02 mm^-1, i.e.
  // radii of 1 m down to 5 cm; 0 for a symmetric tip). point_spacing_mm: recorded path points
  // are this far apart (the last one, at the tip, may be closer). Throws InputError on bad values.
  CutPath(const Eigen::Vector3d& entry_point_mm, const Eigen::Vector3d& cutting_direction,
          const Eigen::Vector3d& bevel_side_at_zero, double kappa_bevel_per_mm,
          double point_spacing_mm = 0.5);

  // Sets the needle's rotation about its axis (absolute, relative to the angle-0 bevel side).
  void set_needle_angle(double angle_rad);
  double needle_angle_rad() const { return needle_angle_rad_; }

  // Cuts ds_mm further with the current bevel plane: an exact circular arc (or a line).
  void advance(double ds_mm);

  // Cuts ds_mm while the schedule's key runs linearly from key_begin to key_end (depth or time
  // over this advance): sub-steps at keyframes and at most max_angle_step_rad of rotation each,
  // each cut at its mid-step angle.
  void advance(double ds_mm, const RotationSchedule& schedule, double key_begin, double key_end,
               double max_angle_step_rad = 0.5 * 3.14159265358979323846 / 180.0);

  double kappa_bevel_per_mm() const { return kappa_; }
  double length_mm() const { return arc_lengths_.back(); }
  const std::vector<Eigen::Vector3d>& points() const { return points_; }
  const std::vector<double>& arc_lengths() const { return arc_lengths_; }
  const Eigen::Vector3d& entry_point() const { return points_.front(); }
  const Eigen::Vector3d& tip_point() const { return points_.back(); }
  const Eigen::Vector3d& cutting_direction() const { return direction_; }
  // The current bevel side b and bevel-plane normal n = t x b at the tip.
  Eigen::Vector3d bevel_side() const;
  Eigen::Vector3d bevel_plane_normal() const;

  // The point at arc length s (clamped to [0, length]); tangent interpolated between segments.
  PathPoint locate(double arc_length_mm) const;

  // The closest point of the path (polyline, extended beyond the tip along the cutting
  // direction) to x.
  PathPoint project(const Eigen::Vector3d& x) const;

 private:
  double kappa_;
  double spacing_;
  double needle_angle_rad_ = 0.0;
  Eigen::Vector3d direction_;
  Eigen::Vector3d side_at_zero_;  // transported with the tip frame, never twisted
  std::vector<Eigen::Vector3d> points_;
  std::vector<double> arc_lengths_;
  std::vector<Eigen::Vector3d> tangents_;
  bool tip_is_provisional_ = false;  // the last point moves on with the tip until spacing is met
};

}  // namespace prostasim::needle
