// The needle as a chain of corotational Timoshenko beams against closed-form cantilevers
// (tip force with and without shear, tip moment, axial, torsion, a moment that rolls it into a
// quarter circle), base motion by the insertion device, compliance blocks and bad input.
#include <gtest/gtest.h>

#include <cmath>

#include "prostasim/needle/beam_rotation.hpp"
#include "prostasim/needle/needle_beam.hpp"
#include "prostasim/pipeline/errors.hpp"

using namespace prostasim;
using namespace prostasim::needle;

namespace {
constexpr double kPi = 3.14159265358979323846;

needle::NeedleBeam make_needle(const needle::NeedleParameters& p,
                           const Eigen::Vector3d& axis = Eigen::Vector3d::UnitX(),
                           const Eigen::Vector3d& side = Eigen::Vector3d::UnitY()) {
  return needle::NeedleBeam(p, needle::straight_needle_nodes(p, Eigen::Vector3d(1.0, -2.0, 3.0), axis),
                        side);
}

Eigen::VectorXd tip_load(const needle::NeedleBeam& n, const Eigen::Vector3d& force,
                         const Eigen::Vector3d& moment = Eigen::Vector3d::Zero()) {
  Eigen::VectorXd f = Eigen::VectorXd::Zero(n.dof_count());
  f.segment<3>(n.dof_count() - 6) = force;
  f.segment<3>(n.dof_count() - 3) = moment;
  return f;
}

double bending_stiffness(const needle::NeedleBeam& n) {
  return n.section().young_modulus_kpa * n.section().second_moment_mm4;
}

double shear_flexibility(const needle::NeedleBeam& n) {  // L / (kappa G A)
  const needle::BeamSection& s = n.section();
  return n.parameters().length_mm / (s.shear_coefficient * s.shear_modulus_kpa * s.area_mm2);
}

Eigen::Vector3d tip_displacement(const needle::NeedleBeam& n) {
  return n.tip_position() - n.reference_position(n.node_count() - 1);
}
}  // namespace

TEST(NeedleBeam, RealNeedleCantileverTipForce) {
  needle::NeedleParameters p;  // 1 mm Nitinol, 60 mm, 2 mm elements
  needle::NeedleBeam needle = make_needle(p);
  ASSERT_EQ(needle.node_count(), 31);
  ASSERT_EQ(needle.dof_count(), 186);
  const double force_mn = 10.0;
  const auto summary = needle.solve_static(tip_load(needle, {0.0, force_mn, 0.0}));
  ASSERT_TRUE(summary.converged) << summary.message;
  EXPECT_LE(summary.iterations, 6);
  const double L = p.length_mm;
  const double euler_bernoulli = force_mn * L * L * L / (3.0 * bending_stiffness(needle));
  const double timoshenko = euler_bernoulli + force_mn * shear_flexibility(needle);
  const Eigen::Vector3d d = tip_displacement(needle);
  EXPECT_NEAR(d.y(), timoshenko, 5e-3 * timoshenko);
  EXPECT_NEAR(d.y(), euler_bernoulli, 5e-3 * euler_bernoulli);  // slender: shear negligible
  // Tighter than the brief asks: only the geometric nonlinearity ((d/L)^2 ~ 1e-5) remains.
  EXPECT_NEAR(d.y(), timoshenko, 1e-4 * timoshenko);
  EXPECT_NEAR(d.z(), 0.0, 1e-9);
}

TEST(NeedleBeam, ShortThickBeamShowsTimoshenkoShear) {
  needle::NeedleParameters p;
  p.diameter_mm = 10.0;
  p.length_mm = 20.0;
  p.element_length_mm = 2.0;
  needle::NeedleBeam beam = make_needle(p, Eigen::Vector3d(1.0, 1.0, 0.0), Eigen::Vector3d::UnitZ());
  const double L = p.length_mm;
  const double force_mn = 1e4;  // tip deflection ~5e-4 L: linear regime
  const Eigen::Vector3d lateral = Eigen::Vector3d(-1.0, 1.0, 0.0).normalized();
  const auto summary = beam.solve_static(tip_load(beam, force_mn * lateral));
  ASSERT_TRUE(summary.converged) << summary.message;
  const double euler_bernoulli = force_mn * L * L * L / (3.0 * bending_stiffness(beam));
  const double timoshenko = euler_bernoulli + force_mn * shear_flexibility(beam);
  const double deflection = tip_displacement(beam).dot(lateral);
  EXPECT_NEAR(deflection, timoshenko, 5e-3 * timoshenko);
  EXPECT_GT(timoshenko / euler_bernoulli, 1.10);  // shear is visible here...
  EXPECT_GT(std::abs(deflection - euler_bernoulli), 0.08 * euler_bernoulli);  // ...and modelled
}

TEST(NeedleBeam, TipMomentAxialAndTorsion) {
  needle::NeedleParameters p;
  const double L = p.length_mm;
  {
    needle::NeedleBeam needle = make_needle(p);
    const double moment = 1000.0;  // mN mm
    ASSERT_TRUE(needle.solve_static(tip_load(needle, Eigen::Vector3d::Zero(), {0.0, 0.0, moment}))
                    .converged);
    const double ei = bending_stiffness(needle);
    const double expected_deflection = moment * L * L / (2.0 * ei);
    EXPECT_NEAR(tip_displacement(needle).y(), expected_deflection, 5e-3 * expected_deflection);
    const double angle = needle::rotation_log(needle.rotation(needle.node_count() - 1)).z();
    EXPECT_NEAR(angle, moment * L / ei, 1e-6 * moment * L / ei);
  }
  {
    needle::NeedleBeam needle = make_needle(p);
    const double force = 500.0;
    ASSERT_TRUE(needle.solve_static(tip_load(needle, {force, 0.0, 0.0})).converged);
    const double expected = force * L / (needle.section().young_modulus_kpa * needle.section().area_mm2);
    EXPECT_NEAR(tip_displacement(needle).x(), expected, 1e-6 * expected);
  }
  {
    needle::NeedleBeam needle = make_needle(p);
    const double torque = 200.0;
    ASSERT_TRUE(
        needle.solve_static(tip_load(needle, Eigen::Vector3d::Zero(), {torque, 0.0, 0.0})).converged);
    const double expected =
        torque * L / (needle.section().shear_modulus_kpa * needle.section().polar_moment_mm4);
    const Eigen::Vector3d twist = needle::rotation_log(needle.rotation(needle.node_count() - 1));
    EXPECT_NEAR(twist.x(), expected, 1e-6 * expected);
    EXPECT_LT(tip_displacement(needle).norm(), 1e-9);
  }
}

TEST(NeedleBeam, MomentRollsTheNeedleIntoAQuarterCircle) {
  // A large-rotation check of the corotational update: a tip moment M = (pi/2) EI / L bends the
  // cantilever into a quarter circle of radius EI / M; a small-displacement beam cannot do this.
  needle::NeedleParameters p;
  needle::NeedleBeam needle = make_needle(p);
  const double L = p.length_mm;
  const double radius = 2.0 * L / kPi;
  const double moment = bending_stiffness(needle) / radius;
  needle::NeedleSolveSettings settings;
  settings.load_steps = 4;
  const auto summary = needle.solve_static(tip_load(needle, {0, 0, 0}, {0, 0, moment}), settings);
  ASSERT_TRUE(summary.converged) << summary.message;
  const Eigen::Vector3d d = needle.tip_position() - needle.reference_position(0);
  EXPECT_NEAR(d.x(), radius, 1e-3 * L);
  EXPECT_NEAR(d.y(), radius, 1e-3 * L);
  EXPECT_NEAR(d.z(), 0.0, 1e-9);
  const Eigen::Vector3d tip_rotation = needle::rotation_log(needle.rotation(needle.node_count() - 1));
  EXPECT_NEAR(tip_rotation.z(), kPi / 2.0, 1e-6);
  // Every node lies on the circle (chords of the arc: radius error ~ (l/R)^2 / 24).
  const Eigen::Vector3d centre = needle.reference_position(0) + Eigen::Vector3d(0.0, radius, 0.0);
  for (int i = 0; i < needle.node_count(); ++i)
    EXPECT_NEAR((needle.position(i) - centre).norm(), radius, 1e-3 * radius) << "node " << i;
}

TEST(NeedleBeam, BaseAdvanceAndTwistMoveTheNeedleRigidly) {
  needle::NeedleParameters p;
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
  needle::NeedleBeam needle = make_needle(p, axis, Eigen::Vector3d::UnitZ());
  needle.set_base_target({5.0, kPi / 2.0});
  const auto summary = needle.solve_static(Eigen::VectorXd::Zero(needle.dof_count()));
  ASSERT_TRUE(summary.converged) << summary.message;
  const Eigen::Matrix3d expected_rotation = needle::rotation_about(axis, kPi / 2.0);
  for (int i = 0; i < needle.node_count(); ++i) {
    EXPECT_LT((needle.position(i) - (needle.reference_position(i) + 5.0 * axis)).norm(), 1e-9);
    EXPECT_LT((needle.rotation(i) - expected_rotation).norm(), 1e-9);
  }
  EXPECT_LT(needle.internal_force().norm(), 1e-6);
  // The bevel side turned by 90 degrees about the needle axis.
  const Eigen::Matrix3d tip = needle.tip_frame();
  const Eigen::Matrix3d initial = needle::beam_frame(axis, Eigen::Vector3d::UnitZ());
  EXPECT_LT((tip.col(0) - axis).norm(), 1e-9);
  EXPECT_LT((tip.col(1) - initial.col(2)).norm(), 1e-9);
  // A 180 degree twist in one call is fine too: the spin about the axis is exact.
  needle.set_base_target({5.0, 1.5 * kPi});
  ASSERT_TRUE(needle.solve_static(Eigen::VectorXd::Zero(needle.dof_count())).converged);
  EXPECT_LT((needle.tip_frame().col(1) + initial.col(2)).norm(), 1e-9);
}

TEST(NeedleBeam, ComplianceBlocksMatchTheCantilever) {
  needle::NeedleParameters p;
  needle::NeedleBeam needle = make_needle(p);
  const int tip = needle.node_count() - 1;
  const int mid = tip / 2;
  const Eigen::SparseMatrix<double> h = needle.constraint_rows(
      {{tip, Eigen::Vector3d::UnitY()}, {tip, Eigen::Vector3d::UnitZ()}, {mid, Eigen::Vector3d::UnitY()}});
  const Eigen::MatrixXd c = needle.compliance(h);
  ASSERT_EQ(c.rows(), needle.dof_count());
  ASSERT_EQ(c.cols(), 3);
  const Eigen::MatrixXd w = h * c;
  const double L = p.length_mm;
  const double ei = bending_stiffness(needle);
  const double tip_compliance = L * L * L / (3.0 * ei) + shear_flexibility(needle);
  EXPECT_NEAR(w(0, 0), tip_compliance, 1e-6 * tip_compliance);
  EXPECT_NEAR(w(1, 1), tip_compliance, 1e-6 * tip_compliance);
  EXPECT_NEAR(w(0, 1), 0.0, 1e-9 * tip_compliance);
  // Maxwell-Betti: deflection at L/2 from a tip load, a^2 (3L - a) / 6EI (+ shear a/kGA).
  const double a = L / 2.0;
  const double cross = a * a * (3.0 * L - a) / (6.0 * ei) + 0.5 * shear_flexibility(needle);
  EXPECT_NEAR(w(2, 0), cross, 1e-6 * cross);
  EXPECT_NEAR(w(0, 2), cross, 1e-6 * cross);
  EXPECT_TRUE(c.topRows(6).isZero(0.0));  // clamped base
  // The free motion under a tip force is the compliance column times the force.
  const Eigen::VectorXd dq = needle.free_motion(tip_load(needle, {0.0, 3.0, 0.0}));
  EXPECT_LT((dq - 3.0 * c.col(0)).norm(), 1e-9 * dq.norm());
  // ... and includes the base motion when the device moves.
  needle.set_base_target({2.0, 0.0});
  const Eigen::VectorXd advance = needle.free_motion(Eigen::VectorXd::Zero(needle.dof_count()));
  for (int i = 0; i < needle.node_count(); ++i)
    EXPECT_LT((advance.segment<3>(6 * i) - Eigen::Vector3d(2.0, 0.0, 0.0)).norm(), 1e-9);
}

TEST(NeedleBeam, RejectsBadInput) {
  const Eigen::Vector3d o = Eigen::Vector3d::Zero(), x = Eigen::Vector3d::UnitX();
  auto bad = [&](auto change) {
    needle::NeedleParameters p;
    change(p);
    return p;
  };
  EXPECT_THROW(needle::straight_needle_nodes(bad([](auto& p) { p.diameter_mm = 0.0; }), o, x),
               prostasim::pipeline::InputError);
  EXPECT_THROW(needle::straight_needle_nodes(bad([](auto& p) { p.diameter_mm = -1.0; }), o, x),
               prostasim::pipeline::InputError);
  EXPECT_THROW(needle::straight_needle_nodes(bad([](auto& p) { p.young_modulus_kpa = -5.0; }), o, x),
               prostasim::pipeline::InputError);
  EXPECT_THROW(needle::straight_needle_nodes(bad([](auto& p) { p.poisson_ratio = 0.6; }), o, x),
               prostasim::pipeline::InputError);
  EXPECT_THROW(needle::straight_needle_nodes(bad([](auto& p) { p.length_mm = 0.0; }), o, x),
               prostasim::pipeline::InputError);
  EXPECT_THROW(needle::straight_needle_nodes(bad([](auto& p) { p.element_length_mm = 80.0; }), o, x),
               prostasim::pipeline::InputError);
  EXPECT_THROW(needle::straight_needle_nodes(bad([](auto& p) { p.bevel_angle_deg = 0.0; }), o, x),
               prostasim::pipeline::InputError);
  EXPECT_THROW(needle::straight_needle_nodes(needle::NeedleParameters{}, o, Eigen::Vector3d::Zero()),
               prostasim::pipeline::InputError);
  try {
    needle::straight_needle_nodes(bad([](auto& p) { p.diameter_mm = -1.0; }), o, x);
    FAIL();
  } catch (const prostasim::pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("diameter_mm"), std::string::npos) << e.what();
  }
  // A centre line that disagrees with length_mm.
  needle::NeedleParameters p;
  std::vector<Eigen::Vector3d> nodes = needle::straight_needle_nodes(p, o, x);
  nodes.back() += Eigen::Vector3d(1.0, 0.0, 0.0);
  EXPECT_THROW(needle::NeedleBeam(p, nodes, Eigen::Vector3d::UnitY()), prostasim::pipeline::InputError);
}
