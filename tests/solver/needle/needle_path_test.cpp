// The bevel-tip path model (Webster et al. 2006): straight cuts for a symmetric tip, circular
// arcs of radius 1/kappa for a bevel, reversed curvature after a 180 degree rotation, rotation
// schedules and bad input.
#include <gtest/gtest.h>

#include <cmath>

#include "prostasim/needle/needle_path.hpp"
#include "prostasim/pipeline/errors.hpp"

using namespace prostasim;
using namespace prostasim::needle;

namespace {
constexpr double kPi = 3.14159265358979323846;
const Eigen::Vector3d kEntry(10.0, -5.0, 2.0);
const Eigen::Vector3d kDirection = Eigen::Vector3d(0.2, 0.9, -0.3).normalized();
const Eigen::Vector3d kSideHint(1.0, 0.0, 0.0);

Eigen::Vector3d side_at_zero() {
  return (kSideHint - kSideHint.dot(kDirection) * kDirection).normalized();
}

// Cuts depth_mm in 1 mm steps following a depth-keyed schedule.
needle::CutPath cut(double kappa, double depth_mm, const needle::RotationSchedule& schedule = {}) {
  needle::CutPath path(kEntry, kDirection, kSideHint, kappa);
  for (double d = 0.0; d < depth_mm - 1e-12; d += 1.0)
    path.advance(std::min(1.0, depth_mm - d), schedule, d, std::min(d + 1.0, depth_mm));
  return path;
}

double lateral_offset(const Eigen::Vector3d& p) {
  const Eigen::Vector3d r = p - kEntry;
  return (r - r.dot(kDirection) * kDirection).norm();
}

// Curvature of the circle through three points, signed about `normal`.
double signed_curvature(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                        const Eigen::Vector3d& c, const Eigen::Vector3d& normal) {
  const Eigen::Vector3d cross = (b - a).cross(c - b);
  const double k = 2.0 * cross.norm() / ((b - a).norm() * (c - b).norm() * (c - a).norm());
  return cross.dot(normal) >= 0.0 ? k : -k;
}

struct CircleFit {
  Eigen::Vector3d centre;
  double radius;
  double max_residual;
  double max_out_of_plane;
};

// Least-squares plane (principal axes), then the algebraic (Kasa) circle fit in that plane.
CircleFit fit_circle(const std::vector<Eigen::Vector3d>& points) {
  const int n = static_cast<int>(points.size());
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p / n;
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& p : points) scatter += (p - mean) * (p - mean).transpose();
  // Eigenvalues ascend: the plane normal is the first eigenvector.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  const Eigen::Vector3d u = eig.eigenvectors().col(2), v = eig.eigenvectors().col(1),
                        w = eig.eigenvectors().col(0);
  Eigen::MatrixXd a(n, 3);
  Eigen::VectorXd rhs(n);
  CircleFit fit{};
  for (int i = 0; i < n; ++i) {
    const double x = (points[i] - mean).dot(u), y = (points[i] - mean).dot(v);
    a.row(i) << 2 * x, 2 * y, 1.0;
    rhs(i) = x * x + y * y;
    fit.max_out_of_plane = std::max(fit.max_out_of_plane, std::abs((points[i] - mean).dot(w)));
  }
  const Eigen::Vector3d sol = a.colPivHouseholderQr().solve(rhs);
  fit.centre = mean + sol(0) * u + sol(1) * v;
  fit.radius = std::sqrt(sol(2) + sol(0) * sol(0) + sol(1) * sol(1));
  for (const auto& p : points)
    fit.max_residual = std::max(fit.max_residual, std::abs((p - fit.centre).norm() - fit.radius));
  return fit;
}
}  // namespace

TEST(CutPath, SymmetricTipGoesStraight) {
  // Even while the needle spins: a symmetric tip has no preferred side.
  const needle::RotationSchedule spin(needle::RotationSchedule::Key::depth_mm, {{0, 0}, {60, 720}});
  const needle::CutPath path = cut(0.0, 60.0, spin);
  EXPECT_NEAR(path.length_mm(), 60.0, 1e-12);
  for (const auto& p : path.points()) EXPECT_LT(lateral_offset(p), 1e-6);
  EXPECT_LT((path.tip_point() - (kEntry + 60.0 * kDirection)).norm(), 1e-9);
}

TEST(CutPath, BevelTipCutsACircularArcOfRadiusOneOverKappa) {
  const double kappa = 0.01;  // 10 m^-1: radius 100 mm
  const needle::CutPath path = cut(kappa, 60.0);
  const CircleFit fit = fit_circle(path.points());
  EXPECT_NEAR(fit.radius, 1.0 / kappa, 1e-6 / kappa);
  EXPECT_LT(fit.max_residual, 1e-9);
  EXPECT_LT(fit.max_out_of_plane, 1e-9);
  // Curving toward the bevel side: the centre sits 1/kappa from the entry along it.
  EXPECT_LT((fit.centre - (kEntry + side_at_zero() / kappa)).norm(), 1e-6);
  // Constant curvature all along.
  const auto& p = path.points();
  const Eigen::Vector3d normal = kDirection.cross(side_at_zero());
  for (std::size_t i = 1; i + 1 < p.size(); ++i)
    EXPECT_NEAR(signed_curvature(p[i - 1], p[i], p[i + 1], normal), kappa, 1e-6 * kappa);
  // The cutting direction has turned by kappa * s.
  EXPECT_NEAR(std::acos(path.cutting_direction().dot(kDirection)), kappa * 60.0, 1e-12);
}

TEST(CutPath, LateralOffsetGrowsLikeKappaSSquaredOverTwo) {
  const double kappa = 0.005;
  for (double s : {5.0, 10.0, 20.0}) {
    const needle::CutPath path = cut(kappa, s);
    const double offset = lateral_offset(path.tip_point());
    EXPECT_NEAR(offset, (1.0 - std::cos(kappa * s)) / kappa, 1e-12);
    EXPECT_NEAR(offset, kappa * s * s / 2.0, 1e-2 * kappa * s * s / 2.0);
  }
}

TEST(CutPath, HalfTurnMidwayReversesTheCurvature) {
  const double kappa = 0.01;
  const needle::RotationSchedule flip(needle::RotationSchedule::Key::depth_mm,
                                  {{0, 0}, {30, 0}, {30, 180}});
  const needle::CutPath path = cut(kappa, 60.0, flip);
  const auto& p = path.points();
  const auto& s = path.arc_lengths();
  const Eigen::Vector3d normal = kDirection.cross(side_at_zero());
  for (std::size_t i = 1; i + 1 < p.size(); ++i) {
    const double k = signed_curvature(p[i - 1], p[i], p[i + 1], normal);
    if (s[i + 1] <= 30.0 + 1e-9) {
      EXPECT_NEAR(k, kappa, 1e-6 * kappa);
    }
    if (s[i - 1] >= 30.0 - 1e-9) {
      EXPECT_NEAR(k, -kappa, 1e-6 * kappa);
    }
  }
  // An S: the direction comes back to the initial one, the offset doubles that of one arc.
  EXPECT_LT((path.cutting_direction() - kDirection).norm(), 1e-12);
  EXPECT_NEAR(lateral_offset(path.tip_point()), 2.0 * (1.0 - std::cos(kappa * 30.0)) / kappa, 1e-9);
  EXPECT_NEAR(path.needle_angle_rad(), kPi, 1e-15);
  // Without the flip the tip would be much further off the axis.
  EXPECT_GT(lateral_offset(cut(kappa, 60.0).tip_point()), 1.9 * lateral_offset(path.tip_point()));
}

TEST(CutPath, QuarterTurnCurvesIntoTheBevelPlaneNormal) {
  const needle::RotationSchedule quarter(needle::RotationSchedule::Key::depth_mm, {{0, 90}});
  const needle::CutPath path = cut(0.01, 20.0, quarter);
  const Eigen::Vector3d expected_side = kDirection.cross(side_at_zero());
  const Eigen::Vector3d r = path.tip_point() - kEntry;
  EXPECT_NEAR(r.dot(expected_side), (1.0 - std::cos(0.2)) / 0.01, 1e-9);
  EXPECT_NEAR(r.dot(side_at_zero()), 0.0, 1e-9);
}

TEST(CutPath, FastSpinningCancelsTheBevel) {
  // Duty-cycled spinning (needle steering's way to go straight): ten turns over 60 mm.
  const needle::RotationSchedule spin(needle::RotationSchedule::Key::depth_mm, {{0, 0}, {60, 3600}});
  const double spun = lateral_offset(cut(0.01, 60.0, spin).tip_point());
  const double plain = lateral_offset(cut(0.01, 60.0).tip_point());
  EXPECT_LT(spun, 0.05 * plain);
}

TEST(CutPath, TimeKeyedScheduleAtOneMillimetrePerSecond) {
  const needle::RotationSchedule by_time(needle::RotationSchedule::Key::time_s, {{0, 0}, {30, 0}, {30, 180}});
  needle::CutPath path(kEntry, kDirection, kSideHint, 0.01);
  for (int t = 0; t < 60; ++t) path.advance(1.0, by_time, t, t + 1.0);  // 1 mm/s, 1 s steps
  const needle::RotationSchedule by_depth(needle::RotationSchedule::Key::depth_mm, {{0, 0}, {30, 0}, {30, 180}});
  EXPECT_LT((path.tip_point() - cut(0.01, 60.0, by_depth).tip_point()).norm(), 1e-9);
  // Ten 0.1 s steps of 0.1 mm give the same path as one 1 mm step (an exact arc per step).
  needle::CutPath fine(kEntry, kDirection, kSideHint, 0.01);
  for (int k = 0; k < 600; ++k) fine.advance(0.1, by_time, 0.1 * k, 0.1 * (k + 1));
  EXPECT_LT((fine.tip_point() - path.tip_point()).norm(), 1e-9);
}

TEST(CutPath, LocateAndProject) {
  const needle::CutPath path = cut(0.01, 30.0);
  const needle::PathPoint mid = path.locate(15.0);
  EXPECT_NEAR(mid.arc_length_mm, 15.0, 1e-12);
  const needle::PathPoint projected = path.project(mid.position + 0.3 * path.bevel_plane_normal());
  EXPECT_NEAR(projected.arc_length_mm, 15.0, 1e-6);
  EXPECT_LT((projected.position - mid.position).norm(), 1e-6);
  // Beyond the tip a point projects onto the extension along the cutting direction.
  const needle::PathPoint ahead = path.project(path.tip_point() + 2.0 * path.cutting_direction());
  EXPECT_NEAR(ahead.arc_length_mm, 32.0, 1e-9);
  EXPECT_LT((ahead.tangent - path.cutting_direction()).norm(), 1e-12);
}

TEST(RotationSchedule, InterpolatesAndJumps) {
  const needle::RotationSchedule s(needle::RotationSchedule::Key::depth_mm,
                               {{10, 0}, {20, 90}, {20, 180}, {30, 180}});
  EXPECT_DOUBLE_EQ(s.angle_rad_at(0.0), 0.0);
  EXPECT_NEAR(s.angle_rad_at(15.0), kPi / 4, 1e-15);
  EXPECT_NEAR(s.angle_rad_at(20.0), kPi, 1e-15);
  EXPECT_NEAR(s.angle_rad_at(99.0), kPi, 1e-15);
  EXPECT_EQ(s.breakpoints_between(0.0, 25.0), (std::vector<double>{10.0, 20.0}));
  EXPECT_DOUBLE_EQ(needle::RotationSchedule().angle_rad_at(5.0), 0.0);
}

TEST(RotationSchedule, RejectsBadInput) {
  using K = needle::RotationSchedule::Key;
  EXPECT_THROW(needle::RotationSchedule(K::depth_mm, {{10, 0}, {5, 90}}), prostasim::pipeline::InputError);
  EXPECT_THROW(needle::RotationSchedule(K::time_s, {{-1, 0}}), prostasim::pipeline::InputError);
  EXPECT_THROW(needle::RotationSchedule(K::depth_mm, {{0, std::nan("")}}), prostasim::pipeline::InputError);
  EXPECT_THROW(needle::RotationSchedule(K::depth_mm, {{INFINITY, 0}}), prostasim::pipeline::InputError);
  try {
    needle::RotationSchedule(K::time_s, {{0, 0}, {3, 10}, {2, 20}});
    FAIL();
  } catch (const prostasim::pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("entry 3"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("time_s"), std::string::npos) << e.what();
  }
}

TEST(CutPath, RejectsBadInput) {
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX(), y = Eigen::Vector3d::UnitY();
  EXPECT_THROW(needle::CutPath(kEntry, x, y, -0.01), prostasim::pipeline::InputError);
  EXPECT_THROW(needle::CutPath(kEntry, x, y, std::nan("")), prostasim::pipeline::InputError);
  EXPECT_THROW(needle::CutPath(kEntry, Eigen::Vector3d::Zero(), y, 0.01), prostasim::pipeline::InputError);
  EXPECT_THROW(needle::CutPath(kEntry, x, 2.0 * x, 0.01), prostasim::pipeline::InputError);
  needle::CutPath path(kEntry, x, y, 0.01);
  EXPECT_THROW(path.advance(-1.0), prostasim::pipeline::InputError);
}

TEST(CutPath, TinyStepsKeepTheSpacingAndStayOnTheArc) {
  // 10 ms steps at 1 mm/s: 6000 advances of 0.01 mm record ~120 points 0.5 mm apart, not 6000.
  const double kappa = 0.01;
  needle::CutPath path(kEntry, kDirection, kSideHint, kappa);
  for (int k = 0; k < 6000; ++k) path.advance(0.01);
  EXPECT_NEAR(path.length_mm(), 60.0, 1e-9);
  EXPECT_LE(path.points().size(), 122u);
  EXPECT_GE(path.points().size(), 120u);
  const CircleFit fit = fit_circle(path.points());
  EXPECT_NEAR(fit.radius, 1.0 / kappa, 1e-6 / kappa);
  EXPECT_LT(fit.max_residual, 1e-8);
  EXPECT_LT((path.tip_point() - cut(kappa, 60.0).tip_point()).norm(), 1e-9);
}
