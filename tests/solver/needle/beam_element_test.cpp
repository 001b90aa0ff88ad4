// The beam element, its finite rotations and the corotational formulation, checked against
// closed forms, finite differences of the strain energy and rigid-motion invariance.
#include <gtest/gtest.h>

#include <cmath>

#include "prostasim/needle/beam_corotational.hpp"
#include "prostasim/needle/beam_element.hpp"
#include "prostasim/needle/beam_rotation.hpp"
#include "prostasim/pipeline/errors.hpp"

using namespace prostasim;
using namespace prostasim::needle;

namespace {
constexpr double kPi = 3.14159265358979323846;
const needle::BeamSection kNitinol = needle::BeamSection::solid_circle(1.0, 7.5e7, 0.33);

needle::BeamNodePair reference_pair(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return {a, b, Eigen::Matrix3d::Identity(), Eigen::Matrix3d::Identity()};
}
}  // namespace

TEST(BeamSection, SolidCircleConstants) {
  const needle::BeamSection s = kNitinol;
  EXPECT_NEAR(s.area_mm2, kPi / 4.0, 1e-15);
  EXPECT_NEAR(s.second_moment_mm4, kPi / 64.0, 1e-15);
  EXPECT_NEAR(s.polar_moment_mm4, kPi / 32.0, 1e-15);
  EXPECT_NEAR(s.shear_modulus_kpa, 7.5e7 / 2.66, 1e-6);
  EXPECT_NEAR(s.shear_coefficient, 6.0 * 1.33 / (7.0 + 6.0 * 0.33), 1e-15);
  // 1 mm wire, 2 mm element: Phi = 0.56 on one element, yet 3EI/(kGAL^2) = 0.016% over 60 mm.
  EXPECT_NEAR(needle::timoshenko_shear_parameter(s, 2.0),
              12.0 * 2.66 / (s.shear_coefficient * 16.0 * 4.0), 1e-12);
  EXPECT_EQ(needle::timoshenko_shear_parameter(s.euler_bernoulli(), 2.0), 0.0);
}

TEST(BeamSection, RejectsBadInput) {
  EXPECT_THROW(needle::BeamSection::solid_circle(0.0, 7.5e7, 0.33), prostasim::pipeline::InputError);
  EXPECT_THROW(needle::BeamSection::solid_circle(-1.0, 7.5e7, 0.33), prostasim::pipeline::InputError);
  EXPECT_THROW(needle::BeamSection::solid_circle(1.0, 0.0, 0.33), prostasim::pipeline::InputError);
  EXPECT_THROW(needle::BeamSection::solid_circle(1.0, 7.5e7, 0.5), prostasim::pipeline::InputError);
  EXPECT_THROW(needle::BeamSection::solid_circle(std::nan(""), 7.5e7, 0.3), prostasim::pipeline::InputError);
}

TEST(BeamElement, LocalStiffnessIsSymmetricWithSixRigidModes) {
  const needle::BeamMatrix12 k = needle::timoshenko_local_stiffness(kNitinol, 2.0);
  EXPECT_LT((k - k.transpose()).norm(), 1e-9 * k.norm());
  // Rank 6, and positive definite once node 1 is clamped: exactly six rigid modes.
  Eigen::FullPivLU<needle::BeamMatrix12> lu(k);
  lu.setThreshold(1e-10);
  EXPECT_EQ(lu.rank(), 6);
  const Eigen::Matrix<double, 6, 6> clamped = k.block<6, 6>(6, 6);
  EXPECT_EQ(clamped.llt().info(), Eigen::Success);
  // A rigid rotation about z: v = x * theta, rz = theta gives no force.
  needle::BeamVector12 rigid = needle::BeamVector12::Zero();
  rigid(5) = rigid(11) = 1e-3;
  rigid(7) = 2.0 * 1e-3;
  EXPECT_LT((k * rigid).norm(), 1e-9 * k.norm() * 1e-3);
}

TEST(BeamElement, SingleElementCantileverMatchesTimoshenkoFormula) {
  // One element is exact for a tip load: delta = PL^3/3EI + PL/(kappa G A).
  const needle::BeamSection s = needle::BeamSection::solid_circle(10.0, 1e5, 0.3);
  const double L = 20.0;
  const needle::BeamMatrix12 k = needle::timoshenko_local_stiffness(s, L);
  const Eigen::Matrix<double, 6, 6> kff = k.block<6, 6>(6, 6);
  Eigen::Matrix<double, 6, 1> f = Eigen::Matrix<double, 6, 1>::Zero();
  f(1) = 100.0;  // along local y
  f(2) = 50.0;   // along local z
  const Eigen::Matrix<double, 6, 1> u = kff.partialPivLu().solve(f);
  const double ei = s.young_modulus_kpa * s.second_moment_mm4;
  const double shear = L / (s.shear_coefficient * s.shear_modulus_kpa * s.area_mm2);
  EXPECT_NEAR(u(1), 100.0 * (L * L * L / (3 * ei) + shear), 1e-12 * u(1));
  EXPECT_NEAR(u(2), 50.0 * (L * L * L / (3 * ei) + shear), 1e-12 * u(2));
  EXPECT_NEAR(u(5), 100.0 * L * L / (2 * ei), 1e-12 * u(5));
  EXPECT_NEAR(u(4), -50.0 * L * L / (2 * ei), 1e-12 * std::abs(u(4)));
}

TEST(BeamRotation, ExpLogRoundTripAndJacobian) {
  const Eigen::Vector3d theta(0.3, -0.7, 1.1);
  EXPECT_LT((needle::rotation_log(needle::rotation_exp(theta)) - theta).norm(), 1e-14);
  const Eigen::Vector3d tiny(1e-9, -2e-9, 3e-9);
  EXPECT_LT((needle::rotation_log(needle::rotation_exp(tiny)) - tiny).norm(), 1e-22);
  const Eigen::Matrix3d r = needle::rotation_exp(theta);
  EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-14);
  EXPECT_NEAR(r.determinant(), 1.0, 1e-14);
  // d theta = T_s^-1 dw for a spatial spin dw.
  const Eigen::Matrix3d jac_inv = needle::rotation_log_jacobian_inverse(theta);
  const double h = 1e-6;
  for (int c = 0; c < 3; ++c) {
    const Eigen::Vector3d dw = h * Eigen::Vector3d::Unit(c);
    const Eigen::Vector3d fd = (needle::rotation_log(needle::rotation_exp(dw) * r) -
                                needle::rotation_log(needle::rotation_exp(-dw) * r)) / (2 * h);
    EXPECT_LT((fd - jac_inv.col(c)).norm(), 1e-8) << "column " << c;
  }
  EXPECT_LT((needle::rotation_about(Eigen::Vector3d::UnitZ(), kPi / 2) * Eigen::Vector3d::UnitX() -
             Eigen::Vector3d::UnitY()).norm(), 1e-15);
}

TEST(CorotationalBeam, RigidMotionGivesZeroInternalForce) {
  const Eigen::Vector3d a(1.0, 2.0, 3.0), b(2.2, 2.9, 4.1);
  const needle::CorotationalBeam beam(kNitinol, a, b, Eigen::Vector3d::UnitZ());
  const Eigen::Matrix3d q = needle::rotation_exp(Eigen::Vector3d(0.4, -0.9, 0.6));  // ~65 degrees
  const Eigen::Vector3d t(5.0, -3.0, 7.0);
  const needle::BeamNodePair moved{q * a + t, q * b + t, q, q};
  const double scale = beam.local_stiffness().norm();
  EXPECT_LT(beam.internal_force(moved).norm(), 1e-12 * scale);
  EXPECT_LT(beam.local_deformation(moved).norm(), 1e-14);
  // The small-displacement element under the same motion reports large spurious forces: why
  // the corotational frame is needed.
  needle::BeamVector12 u;
  u << q * a + t - a, needle::rotation_log(q), q * b + t - b, needle::rotation_log(q);
  EXPECT_GT((beam.linear_stiffness_global() * u).norm(), 1e-3 * scale);
  // And a non-rigid motion does load it (the check above can fail).
  needle::BeamNodePair bent = moved;
  bent.r2 = needle::rotation_exp(Eigen::Vector3d(0.0, 0.01, 0.0)) * bent.r2;
  EXPECT_GT(beam.internal_force(bent).norm(), 1e-4 * scale);
}

TEST(CorotationalBeam, InternalForceIsTheEnergyGradient) {
  const Eigen::Vector3d a(0.0, 0.0, 0.0), b(2.0, 0.3, -0.1);
  const needle::CorotationalBeam beam(kNitinol, a, b, Eigen::Vector3d::UnitY());
  // A strongly deformed state: stretched, bent both ways, twisted, rotated by ~40 degrees.
  const Eigen::Matrix3d q = needle::rotation_exp(Eigen::Vector3d(0.2, 0.5, -0.3));
  needle::BeamNodePair state{q * a, q * b * 1.01 + Eigen::Vector3d(0.0, 0.02, 0.01),
                         needle::rotation_exp(Eigen::Vector3d(0.05, -0.08, 0.1)) * q,
                         needle::rotation_exp(Eigen::Vector3d(-0.1, 0.06, -0.07)) * q};
  const needle::BeamVector12 f = beam.internal_force(state);
  const double h = 1e-6;
  for (int j = 0; j < 12; ++j) {
    needle::BeamNodePair plus = state, minus = state;
    const bool second = j >= 6;
    const int c = j % 3;
    if ((j % 6) < 3) {
      (second ? plus.x2 : plus.x1)(c) += h;
      (second ? minus.x2 : minus.x1)(c) -= h;
    } else {
      const Eigen::Vector3d spin = h * Eigen::Vector3d::Unit(c);
      (second ? plus.r2 : plus.r1) = needle::rotation_exp(spin) * (second ? plus.r2 : plus.r1);
      (second ? minus.r2 : minus.r1) = needle::rotation_exp(-spin) * (second ? minus.r2 : minus.r1);
    }
    const double fd = (beam.strain_energy(plus) - beam.strain_energy(minus)) / (2 * h);
    EXPECT_NEAR(f(j), fd, 1e-6 * f.norm()) << "DOF " << j;
  }
}

TEST(CorotationalBeam, TangentAtReferenceIsTheLinearStiffness) {
  const Eigen::Vector3d a(0.0, 0.0, 0.0), b(1.0, 1.0, 1.0);
  const needle::CorotationalBeam beam(kNitinol, a, b, Eigen::Vector3d::UnitZ());
  const needle::BeamMatrix12 kt = beam.tangent_stiffness(reference_pair(a, b));
  const needle::BeamMatrix12 k0 = beam.linear_stiffness_global();
  EXPECT_LT((kt - k0).norm(), 1e-7 * k0.norm());
  // Only roundoff of the chord length (l - l0 ~ 1e-16 mm) remains in the undeformed state.
  EXPECT_LT(beam.internal_force(reference_pair(a, b)).norm(), 1e-14 * k0.norm());
}
