#pragma once
// A 3-D Timoshenko beam element of solid circular section (6 DOFs per node: ux uy uz rx ry rz),
// small-strain stiffness in its local frame (x along the beam), and its rotation to global axes.
// Units: mm, kPa (= mN/mm^2), mN, rad.
#include <Eigen/Dense>

namespace prostasim::needle {

using BeamMatrix12 = Eigen::Matrix<double, 12, 12>;
using BeamVector12 = Eigen::Matrix<double, 12, 1>;

// Section and material constants of a beam.
struct BeamSection {
  double area_mm2 = 0.0;
  double second_moment_mm4 = 0.0;  // I about either transverse axis
  double polar_moment_mm4 = 0.0;   // J (torsion constant; 2I for a solid circle)
  double young_modulus_kpa = 0.0;
  double shear_modulus_kpa = 0.0;
  double shear_coefficient = 0.0;  // Timoshenko kappa; 0 means no shear flexibility

  // A = pi d^2/4, I = pi d^4/64, J = 2I, G = E/(2(1+nu)), kappa = 6(1+nu)/(7+6nu).
  // Throws InputError for a non-positive diameter or modulus, or nu outside (-1, 0.5).
  static BeamSection solid_circle(double diameter_mm, double young_modulus_kpa, double poisson_ratio);

  // The same section without shear flexibility (Euler-Bernoulli), for comparisons.
  BeamSection euler_bernoulli() const;
};

// Phi = 12 E I / (kappa G A L^2): the ratio of shear to bending flexibility (0 for Euler-Bernoulli).
double timoshenko_shear_parameter(const BeamSection& section, double length_mm);

// The 12x12 small-displacement stiffness in the local frame; DOF order per node: u v w rx ry rz.
BeamMatrix12 timoshenko_local_stiffness(const BeamSection& section, double length_mm);

// T = blockdiag(F^T, F^T, F^T, F^T) for a local frame F whose columns are the local axes in
// global coordinates: u_local = T u_global, and K_global = T^T K_local T.
BeamMatrix12 beam_global_from_local(const Eigen::Matrix3d& local_frame);

// An orthonormal frame whose first column is along `axis`; the second is `side_hint` made
// orthogonal to the axis (or any perpendicular when the hint is parallel or zero).
Eigen::Matrix3d beam_frame(const Eigen::Vector3d& axis, const Eigen::Vector3d& side_hint);

}  // namespace prostasim::needle
