// Insertion into a rigid medium (the tissue-free coupling): the shaft is held on the cut path
// by sliding constraints and the tip by the tip constraint, solved with the needle compliance.
// Truth: the path model's closed forms (straight line, arc, S-curve) and constraint residuals.
#include <gtest/gtest.h>

#include <cmath>

#include "needle_stiff_medium.hpp"
#include "prostasim/pipeline/errors.hpp"

using namespace prostasim;

namespace {
const Eigen::Vector3d kGuide(5.0, -3.0, 1.0);
const Eigen::Vector3d kAxis = Eigen::Vector3d(0.0, 0.6, 0.8);
const Eigen::Vector3d kSide(1.0, 0.0, 0.0);
const needle::NeedleParameters kNeedle;  // 1 mm Nitinol, 60 mm, 2 mm elements

prostasim::testing::NeedleInStiffMedium make(double kappa, needle::RotationSchedule schedule = {},
                             double gap_mm = 0.0) {
  return prostasim::testing::NeedleInStiffMedium(kNeedle, kGuide, kAxis, kSide,
                                 kGuide + (kNeedle.length_mm + gap_mm) * kAxis, kappa,
                                 std::move(schedule));
}

double lateral(const prostasim::testing::NeedleInStiffMedium& sim, const Eigen::Vector3d& x) {
  const Eigen::Vector3d r = x - sim.path().entry_point();
  return (r - r.dot(kAxis) * kAxis).norm();
}

// Inserts depth_mm in 1 mm steps; every step must converge with the shaft on the path.
void insert(prostasim::testing::NeedleInStiffMedium& sim, double depth_mm) {
  for (int k = 0; k < static_cast<int>(depth_mm); ++k) {
    const prostasim::testing::InsertionStepReport r = sim.step(1.0);
    ASSERT_TRUE(r.converged) << "step " << k << ": " << r.message;
    EXPECT_LT(r.max_constraint_residual_mm, 1e-6) << "step " << k;
    EXPECT_LE(r.iterations, 40) << "step " << k;
    EXPECT_EQ(r.multipliers_mn.size(), r.constraint_count);
    EXPECT_EQ(r.constraint_count, 2 * static_cast<int>(r.constrained_nodes.size()));
  }
}
}  // namespace

TEST(NeedleInStiffMedium, SymmetricTipGoesStraight) {
  prostasim::testing::NeedleInStiffMedium sim = make(0.0);
  insert(sim, 40.0);
  EXPECT_NEAR(sim.path().length_mm(), 40.0, 1e-12);
  EXPECT_LT(lateral(sim, sim.needle().tip_position()), 1e-6);
  for (const auto& x : sim.needle().positions()) EXPECT_LT(lateral(sim, x), 1e-6);
  const auto last = sim.step(0.0);
  EXPECT_LT(last.multipliers_mn.cwiseAbs().maxCoeff(), 1e-6);  // nothing to push against
}

TEST(NeedleInStiffMedium, BevelTipFollowsTheArcAndTheShaftStaysOnThePath) {
  const double kappa = 0.005;  // radius 200 mm
  prostasim::testing::NeedleInStiffMedium sim = make(kappa);
  for (double target : {10.0, 20.0, 30.0}) {
    insert(sim, 10.0);
    const Eigen::Vector3d tip = sim.needle().tip_position();
    // The tip lies on the arc: its offset is that of the path at its arc length ...
    const needle::PathPoint on_path = sim.path().project(tip);
    EXPECT_LT((tip - on_path.position).norm(), 1e-6);
    EXPECT_NEAR(lateral(sim, tip), (1.0 - std::cos(kappa * on_path.arc_length_mm)) / kappa, 1e-6);
    // ... which is kappa s^2 / 2 to leading order, s the inserted depth.
    EXPECT_NEAR(lateral(sim, tip), kappa * target * target / 2.0, 0.01 * kappa * target * target);
    EXPECT_NEAR(on_path.arc_length_mm, target, 1e-2);  // the outer part bends only slightly
  }
  // Every node inside is on the path; the guide-side part stays near the axis.
  const prostasim::testing::InsertionStepReport r = sim.step(0.0);
  for (int i : r.constrained_nodes) {
    const Eigen::Vector3d x = sim.needle().position(i);
    EXPECT_LT((x - sim.path().project(x).position).norm(), 1e-6) << "node " << i;
  }
  // Holding a 1 mm Nitinol wire on a 200 mm radius takes real force: the multipliers say so.
  EXPECT_GT(r.multipliers_mn.cwiseAbs().maxCoeff(), 100.0);
}

TEST(NeedleInStiffMedium, HalfTurnMidwayMakesAnS) {
  const double kappa = 0.005;
  prostasim::testing::NeedleInStiffMedium sim =
      make(kappa, needle::RotationSchedule(needle::RotationSchedule::Key::depth_mm,
                                       {{0, 0}, {20, 0}, {20, 180}}));
  insert(sim, 40.0);
  const Eigen::Vector3d tip = sim.needle().tip_position();
  const double s_curve = 2.0 * (1.0 - std::cos(kappa * 20.0)) / kappa;
  EXPECT_NEAR(lateral(sim, tip), s_curve, 1e-3);
  // The last element points along the guide axis again, and the base turned by 180 degrees.
  const int n = sim.needle().node_count();
  const Eigen::Vector3d last =
      (sim.needle().position(n - 1) - sim.needle().position(n - 2)).normalized();
  EXPECT_GT(last.dot(kAxis), std::cos(0.01));
  EXPECT_NEAR(sim.needle().base_pose().twist_rad, 3.14159265358979323846, 1e-12);
  // Without the turn the same depth ends twice as far off (kappa 40^2/2 against 2 kappa 20^2/2).
  prostasim::testing::NeedleInStiffMedium straight_on = make(kappa);
  insert(straight_on, 40.0);
  EXPECT_GT(lateral(straight_on, straight_on.needle().tip_position()), 1.9 * s_curve);
}

TEST(NeedleInStiffMedium, TravelInTheGuideBeforeTheSurfaceCutsNothing) {
  prostasim::testing::NeedleInStiffMedium sim = make(0.01, {}, 3.0);
  for (int k = 0; k < 3; ++k) {
    const auto r = sim.step(1.0);
    EXPECT_EQ(r.constraint_count, 0);
    EXPECT_EQ(r.depth_mm, 0.0);
  }
  const auto r = sim.step(1.0);
  EXPECT_NEAR(r.depth_mm, 1.0, 1e-12);
  EXPECT_EQ(r.constraint_count, 2);  // the tip only
}

TEST(NeedleInStiffMedium, RejectsBadInput) {
  // The tip already 5 mm inside the medium.
  EXPECT_THROW(prostasim::testing::NeedleInStiffMedium(kNeedle, kGuide, kAxis, kSide,
                                       kGuide + (kNeedle.length_mm - 5.0) * kAxis, 0.01),
               prostasim::pipeline::InputError);
  // The needle does not point at the entry point.
  EXPECT_THROW(prostasim::testing::NeedleInStiffMedium(kNeedle, kGuide, kAxis, kSide,
                                       kGuide + kNeedle.length_mm * kAxis + kSide, 0.01),
               prostasim::pipeline::InputError);
  needle::NeedleParameters thin = kNeedle;
  thin.diameter_mm = 0.0;
  EXPECT_THROW(prostasim::testing::NeedleInStiffMedium(thin, kGuide, kAxis, kSide,
                                       kGuide + kNeedle.length_mm * kAxis, 0.01),
               prostasim::pipeline::InputError);
  // Inserting further than the needle is long.
  prostasim::testing::NeedleInStiffMedium sim = make(0.0);
  EXPECT_THROW(sim.step(kNeedle.length_mm + 1.0), prostasim::pipeline::InputError);
  EXPECT_THROW(sim.step(-1.0), prostasim::pipeline::InputError);
}

TEST(NeedleGaussSeidel, MatchesTheDirectSolveWhenTissueComplianceIsAdded) {
  // W of a needle held at 10 nodes plus a tissue-like local compliance (what the tissue coupling adds):
  // Gauss-Seidel converges; on the needle alone (rigid medium) it crawls, hence the direct
  // default for the rigid-medium mode.
  needle::NeedleBeam needle(kNeedle, needle::straight_needle_nodes(kNeedle, kGuide, kAxis), kSide);
  std::vector<needle::NeedleNodeDirection> rows;
  for (int i = 21; i <= 30; ++i) {
    rows.push_back({i, Eigen::Vector3d(1.0, 0.0, 0.0)});
    rows.push_back({i, kAxis.cross(Eigen::Vector3d(1.0, 0.0, 0.0))});
  }
  const Eigen::SparseMatrix<double> h = needle.constraint_rows(rows);
  const Eigen::MatrixXd w_needle = h * needle.compliance(h);
  const Eigen::MatrixXd w =
      w_needle + 3e-3 * Eigen::MatrixXd::Identity(w_needle.rows(), w_needle.cols());
  Eigen::VectorXd delta(w.rows());
  for (Eigen::Index i = 0; i < delta.size(); ++i) delta(i) = 0.01 * std::sin(1.0 + i);
  const Eigen::VectorXd direct = w.ldlt().solve(-delta);
  Eigen::VectorXd lambda;
  const int sweeps = prostasim::testing::needle_gauss_seidel(w, delta, lambda, 20000, 1e-12);
  EXPECT_LT(sweeps, 20000);
  EXPECT_LT((lambda - direct).norm(), 1e-6 * direct.norm());
  Eigen::VectorXd rigid;
  EXPECT_EQ(prostasim::testing::needle_gauss_seidel(w_needle, delta, rigid, 200, 1e-12), 200);
}
