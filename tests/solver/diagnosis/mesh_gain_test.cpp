// The mesh gain's arithmetic (mesh_gain.hpp): the weighted projection of a refined mesh's
// sensitivity on the model's, and the fitted value carried to the refined meshes' scale.
#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/LU>

#include "prostasim/diagnosis/mesh_gain.hpp"
#include "prostasim/pipeline/errors.hpp"

using namespace prostasim;
using namespace prostasim::diagnosis;

namespace {

EffectParameter stiffness_factor() { return {"stiffness_factor", 1.0, 0.3, 3.0, 0.005, "", 1.3}; }
EffectParameter boundary_stiffness() { return {"boundary_stiffness_kpa_per_mm", 0.0, 0.0, 5.0, 0.005, "", 1.0}; }

}  // namespace

TEST(MeshGain, ARefinedSensitivityAMultipleOfTheModelsHasThatMultipleAsItsGain) {
  const Eigen::VectorXd s = (Eigen::VectorXd(4) << 1.0, -2.0, 0.5, 3.0).finished();
  const Eigen::VectorXd sigma = (Eigen::VectorXd(4) << 1.0, 1.0, 2.0, 20.0).finished();
  EXPECT_NEAR(sensitivity_gain(s, 1.25 * s, sigma), 1.25, 1e-12);
  EXPECT_NEAR(sensitivity_gain(s, -0.5 * s, sigma), -0.5, 1e-12);
}

TEST(MeshGain, ThePartOfTheRefinedSensitivityOffTheModelsDirectionDoesNotCount) {
  // r = 2 s + o with o orthogonal to s in the metric W = diag(1 / sigma^2).
  const Eigen::VectorXd s = (Eigen::VectorXd(3) << 1.0, 1.0, 0.0).finished();
  const Eigen::VectorXd sigma = (Eigen::VectorXd(3) << 1.0, 2.0, 1.0).finished();
  // s^T W o = o0 + o1 / 4 = 0: o = (1, -4, 7).
  const Eigen::VectorXd o = (Eigen::VectorXd(3) << 1.0, -4.0, 7.0).finished();
  EXPECT_NEAR(sensitivity_gain(s, 2.0 * s + o, sigma), 2.0, 1e-12);
}

TEST(MeshGain, TheRowsAreWeightedByTheirSigma) {
  // Row 0 says gain 2, row 1 gain 1; row 1's sigma is 10x row 0's: s^T W r / s^T W s by hand.
  const Eigen::VectorXd s = (Eigen::VectorXd(2) << 1.0, 1.0).finished();
  const Eigen::VectorXd r = (Eigen::VectorXd(2) << 2.0, 1.0).finished();
  const Eigen::VectorXd sigma = (Eigen::VectorXd(2) << 1.0, 10.0).finished();
  EXPECT_NEAR(sensitivity_gain(s, r, sigma), (2.0 + 0.01) / (1.0 + 0.01), 1e-12);
}

TEST(MeshGain, WithModesTheMetricIsTheFloorsWholeCovariance) {
  // g = s^T C^-1 r / s^T C^-1 s with C = diag(sigma^2) + M M^T, against a dense inverse of C.
  const Eigen::VectorXd s = (Eigen::VectorXd(4) << 1.0, 0.5, -1.0, 2.0).finished();
  const Eigen::VectorXd r = (Eigen::VectorXd(4) << 1.3, 0.2, -0.9, 2.6).finished();
  const Eigen::VectorXd sigma = (Eigen::VectorXd(4) << 0.5, 1.0, 1.0, 3.0).finished();
  Eigen::MatrixXd modes(4, 2);
  modes << 1.0, 0.0, 1.0, 0.5, 0.0, 2.0, 0.5, -1.0;
  const Eigen::MatrixXd c = Eigen::MatrixXd(sigma.array().square().matrix().asDiagonal()) + modes * modes.transpose();
  const Eigen::VectorXd c_inv_s = c.inverse() * s;
  const double expected = c_inv_s.dot(r) / c_inv_s.dot(s);
  EXPECT_NEAR(sensitivity_gain(s, r, sigma, modes), expected, 1e-12);
  // The modes change it: a mode takes up part of what the diagonal metric counts.
  EXPECT_GT(std::abs(sensitivity_gain(s, r, sigma) - expected), 1e-3);
  // A mode along s itself does not: C^-1 s only shrinks, in both the numerator and the denominator.
  EXPECT_NEAR(sensitivity_gain(s, r, sigma, 3.0 * s), sensitivity_gain(s, r, sigma), 1e-12);
  EXPECT_THROW(sensitivity_gain(s, r, sigma, Eigen::MatrixXd::Ones(3, 1)), pipeline::InternalError);
}

TEST(MeshGain, NoSensitivityGivesNoGainAndMismatchedSizesAreRefused) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(3), one = Eigen::VectorXd::Ones(3);
  EXPECT_TRUE(std::isnan(sensitivity_gain(zero, one, one)));
  EXPECT_THROW(sensitivity_gain(one, Eigen::VectorXd::Ones(2), one), pipeline::InternalError);
}

TEST(MeshGain, AStiffnessFactorIsCarriedInLogAboutItsNull) {
  // Refined meshes answering with g = 1.1 x the model's sensitivity: the model's mesh needs
  // 1.1 log 1.6 to make what a refined mesh makes with log 1.6, and back.
  const EffectParameter p = stiffness_factor();
  const double on_model = std::exp(1.1 * std::log(1.6));
  EXPECT_NEAR(value_on_refined_scale(p, on_model, 1.1), 1.6, 1e-12);
  // Gain > 1: the refined meshes answer more, so they need a factor nearer 1.
  EXPECT_NEAR(value_on_refined_scale(p, 0.5, 2.0), std::sqrt(0.5), 1e-12);
  EXPECT_DOUBLE_EQ(value_on_refined_scale(p, 1.0, 1.7), 1.0);
}

TEST(MeshGain, AParameterWhoseNullIsZeroIsCarriedLinearly) {
  const EffectParameter p = boundary_stiffness();
  EXPECT_NEAR(value_on_refined_scale(p, 0.9, 0.75), 1.2, 1e-12);
  EXPECT_NEAR(value_on_refined_scale(p, 0.9, 1.5), 0.6, 1e-12);
}

TEST(MeshGain, AGainThatIsNotPositiveLeavesTheValueAsFitted) {
  const EffectParameter p = stiffness_factor();
  EXPECT_DOUBLE_EQ(value_on_refined_scale(p, 1.4, 0.0), 1.4);
  EXPECT_DOUBLE_EQ(value_on_refined_scale(p, 1.4, -0.3), 1.4);
  EXPECT_DOUBLE_EQ(value_on_refined_scale(p, 1.4, std::nan("")), 1.4);
}
