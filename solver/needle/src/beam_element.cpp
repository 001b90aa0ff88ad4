#include "prostasim/needle/beam_element.hpp"

#include <cmath>
#include <string>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::needle {

BeamSection BeamSection::solid_circle(double diameter_mm, double young_modulus_kpa,
                                      double poisson_ratio) {
  PROSTASIM_CHECK(std::isfinite(diameter_mm) && diameter_mm > 0.0, pipeline::InputError,
                  "beam section: diameter_mm must be positive, got " + std::to_string(diameter_mm));
  PROSTASIM_CHECK(std::isfinite(young_modulus_kpa) && young_modulus_kpa > 0.0, pipeline::InputError,
                  "beam section: young_modulus_kpa must be positive, got " +
                      std::to_string(young_modulus_kpa));
  PROSTASIM_CHECK(std::isfinite(poisson_ratio) && poisson_ratio > -1.0 && poisson_ratio < 0.5,
                  pipeline::InputError,
                  "beam section: poisson_ratio must lie in (-1, 0.5), got " +
                      std::to_string(poisson_ratio));
  BeamSection s;
  const double pi = 3.14159265358979323846;
  s.area_mm2 = pi * diameter_mm * diameter_mm / 4.0;
  s.second_moment_mm4 = pi * std::pow(diameter_mm, 4) / 64.0;
  s.polar_moment_mm4 = 2.0 * s.second_moment_mm4;
  s.young_modulus_kpa = young_modulus_kpa;
  s.shear_modulus_kpa = young_modulus_kpa / (2.0 * (1.0 + poisson_ratio));
  s.shear_coefficient = 6.0 * (1.0 + poisson_ratio) / (7.0 + 6.0 * poisson_ratio);
  return s;
}

BeamSection BeamSection::euler_bernoulli() const {
  BeamSection s = *this;
  s.shear_coefficient = 0.0;
  return s;
}

double timoshenko_shear_parameter(const BeamSection& s, double length_mm) {
  if (s.shear_coefficient <= 0.0) return 0.0;
  return 12.0 * s.young_modulus_kpa * s.second_moment_mm4 /
         (s.shear_coefficient * s.shear_modulus_kpa * s.area_mm2 * length_mm * length_mm);
}

BeamMatrix12 timoshenko_local_stiffness(const BeamSection& s, double length_mm) {
  const double L = length_mm;
  const double E = s.young_modulus_kpa;
  const double I = s.second_moment_mm4;
  const double phi = timoshenko_shear_parameter(s, L);
  BeamMatrix12 k = BeamMatrix12::Zero();

  const double axial = E * s.area_mm2 / L;
  k(0, 0) = k(6, 6) = axial;
  k(0, 6) = k(6, 0) = -axial;
  const double torsion = s.shear_modulus_kpa * s.polar_moment_mm4 / L;
  k(3, 3) = k(9, 9) = torsion;
  k(3, 9) = k(9, 3) = -torsion;

  const double c = E * I / ((1.0 + phi) * L * L * L);
  // Bending in the local x-y plane: v' = rz. DOFs v1 rz1 v2 rz2 = 1 5 7 11.
  {
    const int d[4] = {1, 5, 7, 11};
    const double m[4][4] = {{12, 6 * L, -12, 6 * L},
                            {6 * L, (4 + phi) * L * L, -6 * L, (2 - phi) * L * L},
                            {-12, -6 * L, 12, -6 * L},
                            {6 * L, (2 - phi) * L * L, -6 * L, (4 + phi) * L * L}};
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) k(d[a], d[b]) = c * m[a][b];
  }
  // Bending in the local x-z plane: w' = -ry, hence the sign flips. DOFs w1 ry1 w2 ry2 = 2 4 8 10.
  {
    const int d[4] = {2, 4, 8, 10};
    const double m[4][4] = {{12, -6 * L, -12, -6 * L},
                            {-6 * L, (4 + phi) * L * L, 6 * L, (2 - phi) * L * L},
                            {-12, 6 * L, 12, 6 * L},
                            {-6 * L, (2 - phi) * L * L, 6 * L, (4 + phi) * L * L}};
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) k(d[a], d[b]) = c * m[a][b];
  }
  return k;
}

BeamMatrix12 beam_global_from_local(const Eigen::Matrix3d& local_frame) {
  BeamMatrix12 t = BeamMatrix12::Zero();
  for (int b = 0; b < 4; ++b) t.block<3, 3>(3 * b, 3 * b) = local_frame.transpose();
  return t;
}

Eigen::Matrix3d beam_frame(const Eigen::Vector3d& axis, const Eigen::Vector3d& side_hint) {
  const Eigen::Vector3d e1 = axis.normalized();
  Eigen::Vector3d e2 = side_hint - side_hint.dot(e1) * e1;
  if (e2.norm() < 1e-9 * std::max(1.0, side_hint.norm())) {
    // Why: any perpendicular will do; take the global axis least aligned with the beam.
    Eigen::Index least = 0;
    e1.cwiseAbs().minCoeff(&least);
    const Eigen::Vector3d g = Eigen::Vector3d::Unit(least);
    e2 = g - g.dot(e1) * e1;
  }
  e2.normalize();
  Eigen::Matrix3d f;
  f.col(0) = e1;
  f.col(1) = e2;
  f.col(2) = e1.cross(e2);
  return f;
}

}  // namespace prostasim::needle
