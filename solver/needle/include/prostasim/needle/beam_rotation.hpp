#pragma once
// Finite rotations for the corotational beam: the exponential and logarithm of SO(3) and the
// Jacobian that maps a spatial spin variation to a variation of the rotation vector.
// Convention everywhere: a rotation R is perturbed by a spatial (left) spin dw, R -> exp(dw^) R.
#include <Eigen/Dense>

namespace prostasim::needle {

// The skew matrix v^ with v^ a = v x a.
Eigen::Matrix3d skew(const Eigen::Vector3d& v);

// Rodrigues: the rotation by |theta| about theta/|theta|.
Eigen::Matrix3d rotation_exp(const Eigen::Vector3d& theta);

// The rotation vector of R (angle in [0, pi]); smooth near the identity.
Eigen::Vector3d rotation_log(const Eigen::Matrix3d& rotation);

// T_s^-1(theta): for R = exp(theta^) and a spatial spin dw (dR = dw^ R), d theta = T_s^-1 dw.
Eigen::Matrix3d rotation_log_jacobian_inverse(const Eigen::Vector3d& theta);

// The rotation by angle_rad about a unit axis.
Eigen::Matrix3d rotation_about(const Eigen::Vector3d& unit_axis, double angle_rad);

}  // namespace prostasim::needle
