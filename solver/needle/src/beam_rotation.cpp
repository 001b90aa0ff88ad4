#include "prostasim/needle/beam_rotation.hpp"

#include <cmath>

namespace prostasim::needle {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return s;
}

Eigen::Matrix3d rotation_exp(const Eigen::Vector3d& theta) {
  const double angle = theta.norm();
  const Eigen::Matrix3d s = skew(theta);
  // Series below 1e-6 rad keep the coefficients accurate where sin/angle loses digits.
  const double a = angle < 1e-6 ? 1.0 - angle * angle / 6.0 : std::sin(angle) / angle;
  const double b =
      angle < 1e-6 ? 0.5 - angle * angle / 24.0 : (1.0 - std::cos(angle)) / (angle * angle);
  return Eigen::Matrix3d::Identity() + a * s + b * s * s;
}

Eigen::Vector3d rotation_log(const Eigen::Matrix3d& rotation) {
  Eigen::Quaterniond q(rotation);
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const Eigen::Vector3d v = q.vec();
  const double n = v.norm();
  // Why atan2 and not acos: full precision at small angles, where the beam's rotations live.
  if (n < 1e-12) return 2.0 * v / q.w();
  const double angle = 2.0 * std::atan2(n, q.w());
  return (angle / n) * v;
}

Eigen::Matrix3d rotation_log_jacobian_inverse(const Eigen::Vector3d& theta) {
  const double angle = theta.norm();
  const Eigen::Matrix3d s = skew(theta);
  double c;  // (1 - (angle/2) cot(angle/2)) / angle^2
  if (angle < 1e-4) {
    c = 1.0 / 12.0 + angle * angle / 720.0;
  } else {
    const double half = 0.5 * angle;
    c = (1.0 - half * std::cos(half) / std::sin(half)) / (angle * angle);
  }
  return Eigen::Matrix3d::Identity() - 0.5 * s + c * s * s;
}

Eigen::Matrix3d rotation_about(const Eigen::Vector3d& unit_axis, double angle_rad) {
  return rotation_exp(unit_axis.normalized() * angle_rad);
}

}  // namespace prostasim::needle
