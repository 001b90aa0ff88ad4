#include "prostasim/needle/needle_path.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "prostasim/needle/beam_rotation.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::needle {
namespace {
constexpr double kPi = 3.14159265358979323846;
}

RotationSchedule::RotationSchedule(Key key, std::vector<RotationKeyframe> keyframes)
    : key_(key), keyframes_(std::move(keyframes)) {
  const char* unit = key_ == Key::depth_mm ? "depth_mm" : "time_s";
  for (std::size_t i = 0; i < keyframes_.size(); ++i) {
    const RotationKeyframe& k = keyframes_[i];
    const std::string where = "rotation schedule entry " + std::to_string(i + 1) + ": ";
    PROSTASIM_CHECK(std::isfinite(k.key) && k.key >= 0.0, pipeline::InputError,
                    where + unit + " = " + std::to_string(k.key) + " must be finite and >= 0");
    PROSTASIM_CHECK(std::isfinite(k.angle_deg), pipeline::InputError, where + "angle_deg is not finite");
    PROSTASIM_CHECK(i == 0 || k.key >= keyframes_[i - 1].key, pipeline::InputError,
                    where + unit + " = " + std::to_string(k.key) + " is before the previous " +
                        std::to_string(keyframes_[i - 1].key) + " (keys must not decrease)");
  }
}

double RotationSchedule::angle_rad_at(double key) const {
  if (keyframes_.empty()) return 0.0;
  const double to_rad = kPi / 180.0;
  if (key < keyframes_.front().key) return keyframes_.front().angle_deg * to_rad;
  // The last keyframe with key <= query: right-continuous at jumps.
  std::size_t i = 0;
  while (i + 1 < keyframes_.size() && keyframes_[i + 1].key <= key) ++i;
  if (i + 1 == keyframes_.size()) return keyframes_.back().angle_deg * to_rad;
  const RotationKeyframe& a = keyframes_[i];
  const RotationKeyframe& b = keyframes_[i + 1];
  const double t = (key - a.key) / (b.key - a.key);
  return (a.angle_deg + t * (b.angle_deg - a.angle_deg)) * to_rad;
}

std::vector<double> RotationSchedule::breakpoints_between(double from, double to) const {
  std::vector<double> keys;
  for (const RotationKeyframe& k : keyframes_)
    if (k.key > from && k.key < to && (keys.empty() || keys.back() != k.key)) keys.push_back(k.key);
  return keys;
}

CutPath::CutPath(const Eigen::Vector3d& entry_point_mm, const Eigen::Vector3d& cutting_direction,
                 const Eigen::Vector3d& bevel_side_at_zero, double kappa_bevel_per_mm,
                 double point_spacing_mm)
    : kappa_(kappa_bevel_per_mm), spacing_(point_spacing_mm) {
  PROSTASIM_CHECK(entry_point_mm.allFinite(), pipeline::InputError, "cut path: entry point is not finite");
  PROSTASIM_CHECK(cutting_direction.allFinite() && cutting_direction.norm() > 0.0, pipeline::InputError,
                  "cut path: the cutting direction is zero or not finite");
  PROSTASIM_CHECK(std::isfinite(kappa_) && kappa_ >= 0.0 && kappa_ <= 1.0, pipeline::InputError,
                  "cut path: kappa_bevel_per_mm = " + std::to_string(kappa_) +
                      " must lie in [0, 1] (typical 0.001-0.02; 0 = symmetric tip)");
  PROSTASIM_CHECK(std::isfinite(spacing_) && spacing_ > 0.0, pipeline::InputError,
                  "cut path: point_spacing_mm must be positive");
  direction_ = cutting_direction.normalized();
  PROSTASIM_CHECK(bevel_side_at_zero.allFinite(), pipeline::InputError, "cut path: bevel side is not finite");
  Eigen::Vector3d side = bevel_side_at_zero - bevel_side_at_zero.dot(direction_) * direction_;
  PROSTASIM_CHECK(side.norm() > 1e-9 * std::max(1.0, bevel_side_at_zero.norm()), pipeline::InputError,
                  "cut path: the bevel side is zero or parallel to the cutting direction");
  side_at_zero_ = side.normalized();
  points_.push_back(entry_point_mm);
  arc_lengths_.push_back(0.0);
  tangents_.push_back(direction_);
}

void CutPath::set_needle_angle(double angle_rad) {
  PROSTASIM_CHECK(std::isfinite(angle_rad), pipeline::InputError, "cut path: needle angle is not finite");
  needle_angle_rad_ = angle_rad;
}

Eigen::Vector3d CutPath::bevel_side() const {
  return std::cos(needle_angle_rad_) * side_at_zero_ +
         std::sin(needle_angle_rad_) * direction_.cross(side_at_zero_);
}

Eigen::Vector3d CutPath::bevel_plane_normal() const { return direction_.cross(bevel_side()); }

void CutPath::advance(double ds_mm) {
  PROSTASIM_CHECK(std::isfinite(ds_mm) && ds_mm >= 0.0, pipeline::InputError,
                  "cut path: advance ds_mm = " + std::to_string(ds_mm) + " must be >= 0");
  if (ds_mm == 0.0) return;
  const int pieces = std::max(1, static_cast<int>(std::ceil(ds_mm / spacing_ - 1e-9)));
  const double h = ds_mm / pieces;
  const Eigen::Vector3d normal = bevel_plane_normal();
  // Exact arc of one piece: chord components along t and b.
  const double angle = kappa_ * h;
  const double along = kappa_ > 0.0 ? std::sin(angle) / kappa_ : h;
  const double across = kappa_ > 0.0 ? (1.0 - std::cos(angle)) / kappa_ : 0.0;
  const Eigen::Matrix3d turn = rotation_about(normal, angle);
  for (int k = 0; k < pieces; ++k) {
    const Eigen::Vector3d side = bevel_side();
    const Eigen::Vector3d next = points_.back() + along * direction_ + across * side;
    const double s_next = arc_lengths_.back() + h;
    // Why a provisional tip point: many tiny steps (10 ms at 1 mm/s) would otherwise leave
    // thousands of points; the tip moves on until a spacing is complete, then the point stays.
    // The tip itself stays exact (the frame is integrated exactly); chords deviate from the arc
    // by at most kappa spacing^2 / 8.
    if (tip_is_provisional_) {
      points_.pop_back();
      arc_lengths_.pop_back();
      tangents_.pop_back();
    }
    points_.push_back(next);
    arc_lengths_.push_back(s_next);
    direction_ = (turn * direction_).normalized();
    // Why transport the angle-0 side with the same turn: the tip frame rotates as one body
    // (no twist while cutting), so b stays at needle_angle from it.
    side_at_zero_ = turn * side_at_zero_;
    side_at_zero_ = (side_at_zero_ - side_at_zero_.dot(direction_) * direction_).normalized();
    tangents_.push_back(direction_);
    const double since_fixed = arc_lengths_.back() - arc_lengths_[arc_lengths_.size() - 2];
    tip_is_provisional_ = since_fixed < spacing_ * (1.0 - 1e-9);
  }
}

void CutPath::advance(double ds_mm, const RotationSchedule& schedule, double key_begin,
                      double key_end, double max_angle_step_rad) {
  PROSTASIM_CHECK(std::isfinite(ds_mm) && ds_mm >= 0.0, pipeline::InputError,
                  "cut path: advance ds_mm = " + std::to_string(ds_mm) + " must be >= 0");
  PROSTASIM_CHECK(std::isfinite(key_begin) && std::isfinite(key_end) && key_end >= key_begin,
                  pipeline::InputError, "cut path: schedule keys of an advance must not decrease");
  PROSTASIM_CHECK(max_angle_step_rad > 0.0, pipeline::InputError, "cut path: angle step must be positive");
  if (ds_mm == 0.0) {
    set_needle_angle(schedule.angle_rad_at(key_end));
    return;
  }
  std::vector<double> cuts{key_begin};
  for (double k : schedule.breakpoints_between(key_begin, key_end)) cuts.push_back(k);
  cuts.push_back(key_end);
  for (std::size_t i = 0; i + 1 < cuts.size(); ++i) {
    const double a = cuts[i], b = cuts[i + 1];
    // Within [a, b] the angle is linear: enough sub-steps to bound each step's rotation.
    const double eps = 1e-12 * std::max(1.0, std::abs(b));
    const double swing = std::abs(schedule.angle_rad_at(b - eps) - schedule.angle_rad_at(a + eps));
    const int pieces = std::max(1, static_cast<int>(std::ceil(swing / max_angle_step_rad)));
    for (int p = 0; p < pieces; ++p) {
      const double k0 = a + (b - a) * p / pieces;
      const double k1 = a + (b - a) * (p + 1) / pieces;
      set_needle_angle(schedule.angle_rad_at(0.5 * (k0 + k1)));
      const double share = key_end > key_begin ? (k1 - k0) / (key_end - key_begin) : 1.0;
      advance(ds_mm * share);
    }
  }
  set_needle_angle(schedule.angle_rad_at(key_end));
}

PathPoint CutPath::locate(double s) const {
  PathPoint p;
  const double total = length_mm();
  s = std::clamp(s, 0.0, total);
  p.arc_length_mm = s;
  if (points_.size() == 1) {
    p.position = points_.front();
    p.tangent = direction_;
    return p;
  }
  const auto it = std::upper_bound(arc_lengths_.begin(), arc_lengths_.end(), s);
  std::size_t i = std::min<std::size_t>(std::max<std::ptrdiff_t>(it - arc_lengths_.begin(), 1),
                                        points_.size() - 1);
  const double l = arc_lengths_[i] - arc_lengths_[i - 1];
  const double t = l > 0.0 ? (s - arc_lengths_[i - 1]) / l : 0.0;
  p.position = (1.0 - t) * points_[i - 1] + t * points_[i];
  p.tangent = ((1.0 - t) * tangents_[i - 1] + t * tangents_[i]).normalized();
  return p;
}

PathPoint CutPath::project(const Eigen::Vector3d& x) const {
  PathPoint best;
  double best_distance = std::numeric_limits<double>::infinity();
  const auto consider = [&](double s, const Eigen::Vector3d& point, const Eigen::Vector3d& tangent) {
    const double d = (x - point).squaredNorm();
    if (d < best_distance) {
      best_distance = d;
      best.arc_length_mm = s;
      best.position = point;
      best.tangent = tangent;
    }
  };
  for (std::size_t i = 1; i < points_.size(); ++i) {
    const Eigen::Vector3d seg = points_[i] - points_[i - 1];
    const double l2 = seg.squaredNorm();
    const double t = l2 > 0.0 ? std::clamp((x - points_[i - 1]).dot(seg) / l2, 0.0, 1.0) : 0.0;
    consider(arc_lengths_[i - 1] + t * (arc_lengths_[i] - arc_lengths_[i - 1]),
             points_[i - 1] + t * seg, ((1.0 - t) * tangents_[i - 1] + t * tangents_[i]).normalized());
  }
  // Beyond the tip, along the cutting direction (where the tip constraint acts).
  const double ahead = (x - points_.back()).dot(direction_);
  if (ahead > 0.0 || points_.size() == 1)
    consider(length_mm() + std::max(0.0, ahead), points_.back() + std::max(0.0, ahead) * direction_,
             direction_);
  return best;
}

}  // namespace prostasim::needle
