// Residual analysis on hand-made predictions where every number is known: a constant offset
// along the travel, a transversal residual growing with depth squared, a force that drifts in
// the hold, and the chi-square of pure noise.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>

#include "prostasim/diagnosis/indentation_residuals.hpp"

using namespace prostasim;
using namespace prostasim::diagnosis;

namespace {

// Two markers, samples every 0.5 s over a 10 s push (depth 0.5 t mm) and a 5 s hold.
IndentationPrediction prediction(const std::function<Eigen::Vector3d(int, double)>& d,
                                 const std::function<double(double)>& force) {
  IndentationPrediction p;
  p.marker_ids = {1, 2, 3};
  for (int k = 0; k <= 30; ++k) {
    const double t = 0.5 * k;
    p.time_s.push_back(t);
    p.guide_depth_mm.push_back(0.5 * std::min(t, 10.0));
    p.displacement_mm.push_back({d(1, t), d(2, t), d(3, t)});
    p.force_mN.push_back(force(t));
  }
  return p;
}

ResidualContext context() {
  ResidualContext c;
  c.travel_direction = Eigen::Vector3d::UnitY();
  c.push_end_s = 10.0;
  c.distance_to_contact_mm = {{1, 5.0}, {2, 20.0}, {3, 30.0}};
  return c;
}

InstrumentNoise noise() {
  InstrumentNoise n;
  n.marker_sigma_mm = 0.05;
  n.force_sigma_mN = 1.0;
  return n;
}

}  // namespace

TEST(IndentationResidualAnalysis, ConstantOffsetAlongTheTravel) {
  const auto zero = [](int, double) { return Eigen::Vector3d::Zero(); };
  const auto model = prediction(zero, [](double) { return 0.0; });
  const auto truth = prediction([](int, double) { return Eigen::Vector3d(0, 0.2, 0); }, [](double) { return 0.0; });
  const auto measured = synthesize_indentation_measurements(truth, {{1, {0, 0, 0}}, {2, {1, 0, 0}}, {3, {2, 0, 0}}}, noise(), 1, false);
  const auto a = analyse_indentation_residuals(measured, model, noise(), context());
  EXPECT_NEAR(a.along_fraction, 1.0, 1e-12);
  EXPECT_NEAR(a.marker_vector_rmse_mm, 0.2, 1e-12);
  EXPECT_NEAR(a.marker_rms_mm, 0.2 / std::sqrt(3.0), 1e-12);
  // 31 samples x 3 markers, each (0.2 / 0.05)^2 = 16 in one axis.
  EXPECT_NEAR(a.marker_chi_square, 31 * 3 * 16.0, 1e-9);
  EXPECT_LT(a.p_value, 1e-6);
  EXPECT_NEAR(a.hold_marker_drift_mm, 0.0, 1e-12);
}

TEST(IndentationResidualAnalysis, QuadraticGrowthTransversalAndForceDriftInTheHold) {
  const auto model = prediction([](int, double) { return Eigen::Vector3d::Zero(); }, [](double) { return 0.0; });
  // Marker 1 (near the contact) off by 0.02 depth^2 in x, marker 2 by half, marker 3 by a
  // quarter of it; the force residual grows by 10 mN during the hold. With noise, as measured.
  const auto truth = prediction(
      [](int m, double t) {
        const double depth = 0.5 * std::min(t, 10.0);
        return Eigen::Vector3d((m == 1 ? 0.04 : m == 2 ? 0.02 : 0.01) * depth * depth, 0, 0);
      },
      [](double t) { return t > 10.0 ? 2.0 * (t - 10.0) : 0.0; });
  const auto measured = synthesize_indentation_measurements(truth, {{1, {0, 0, 0}}, {2, {1, 0, 0}}, {3, {2, 0, 0}}}, noise(), 3, true);
  const auto a = analyse_indentation_residuals(measured, model, noise(), context());
  EXPECT_LT(a.along_fraction, 0.05);
  ASSERT_TRUE(a.growth_fitted);
  // The fit uses the excess over the noise floor, so it is close to, not exactly, 2.
  EXPECT_NEAR(a.growth_exponent, 2.0, 0.3);
  EXPECT_NEAR(a.hold_force_drift_mN, 10.0, 5.0);  // two noisy samples of sigma 1 mN
  EXPECT_GT(a.proximity_correlation.at("guide_contact"), 0.99);  // the nearer marker is worse
}

TEST(IndentationResidualAnalysis, PureNoiseIsAtTheNoiseLevel) {
  const auto model = prediction([](int, double) { return Eigen::Vector3d(0.1, 0.2, 0.3); }, [](double t) { return t; });
  int rejected = 0;
  for (unsigned seed = 1; seed <= 20; ++seed) {
    const auto measured = synthesize_indentation_measurements(model, {{1, {0, 0, 0}}, {2, {1, 0, 0}}, {3, {2, 0, 0}}}, noise(), seed, true);
    const auto a = analyse_indentation_residuals(measured, model, noise(), context());
    rejected += a.p_value < 0.01;
    EXPECT_EQ(a.observations, 31 * 3 * 3 + 31);
  }
  EXPECT_LE(rejected, 2);
}
