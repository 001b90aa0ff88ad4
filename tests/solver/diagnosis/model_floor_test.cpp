// The model floor's arithmetic (model_floor.hpp) on hand-computed numbers, and the per-channel
// "anything left?" test it switches on.
#include <gtest/gtest.h>

#include <cmath>

#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/diagnosis/model_floor.hpp"
#include "prostasim/pipeline/errors.hpp"

using namespace prostasim;
using namespace prostasim::diagnosis;

namespace {

// Two marker rows (marker 1) and three force rows, all of sigma 1 (markers) and 20 (force).
Observations observations() {
  Observations o;
  o.values = Eigen::VectorXd::Zero(5);
  o.sigma.resize(5);
  o.sigma << 1.0, 1.0, 20.0, 20.0, 20.0;
  o.group = {1, 1, -1, -1, -1};
  o.channel = {"markers", "markers", "force", "force", "force"};
  o.labels = {"m a", "m b", "f 0", "f 1", "f 2"};
  return o;
}

Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd x(static_cast<Eigen::Index>(v.size()));
  Eigen::Index i = 0;
  for (double e : v) x[i++] = e;
  return x;
}

}  // namespace

TEST(ModelFloor, OneRefinedMeshCorrectsTheNullExactlyAndKeepsAFractionOfTheDifference) {
  const Observations o = observations();
  // Force row 0 is below 10 sigma (before contact): offset; rows 1-2 are scaled.
  const Eigen::VectorXd model = vec({0.5, -1.0, 100.0, 1000.0, 2000.0});
  const Eigen::VectorXd refined = vec({0.2, -0.4, 60.0, 700.0, 1300.0});
  ModelFloorSettings s;
  s.ratio_channels = {"force"};
  s.unknown_fraction = 0.1;
  const ModelFloor f = make_model_floor(o, model, {refined}, s);
  ASSERT_TRUE(f.active);
  EXPECT_NEAR((f.correct(model) - refined).norm(), 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(f.scale[0], 1.0);
  EXPECT_DOUBLE_EQ(f.offset[0], -0.3);
  EXPECT_DOUBLE_EQ(f.scale[2], 1.0);   // 100 mN < 10 x 20 mN: offset
  EXPECT_DOUBLE_EQ(f.offset[2], -40.0);
  EXPECT_DOUBLE_EQ(f.scale[3], 0.7);   // ratio
  EXPECT_DOUBLE_EQ(f.offset[3], 0.0);
  EXPECT_DOUBLE_EQ(f.scale[4], 0.65);
  // A stiffness-like change of the prediction is scaled on the ratio rows, shifted on the others.
  const Eigen::VectorXd stiffer = 1.1 * model;
  EXPECT_NEAR(f.correct(stiffer)[4], 1.1 * 1300.0, 1e-9);
  EXPECT_NEAR(f.correct(stiffer)[1], -1.1 + 0.6, 1e-12);
  // No scatter with one mesh: the floor's sigma is the fraction of |d| alone.
  for (Eigen::Index i = 0; i < 5; ++i) EXPECT_NEAR(f.sigma[i], 0.1 * std::abs(refined[i] - model[i]), 1e-12) << i;
  const Observations w = f.widen(o);
  EXPECT_NEAR(w.sigma[3], std::sqrt(400.0 + 900.0), 1e-9);
  EXPECT_EQ(f.record["ratio_rows"], 2);
  EXPECT_NEAR(f.record["channels"]["markers"]["difference_rms_over_noise"].get<double>(), std::sqrt((0.09 + 0.36) / 2), 1e-12);
}

TEST(ModelFloor, ScatterBetweenSeedsIsPooledPerGroupAndCalibratedByLeavingEachMeshOut) {
  const Observations o = observations();
  const Eigen::VectorXd model = Eigen::VectorXd::Zero(5);
  // Markers: both rows 1, 2, 3 over the three meshes; the force identical on every mesh.
  const std::vector<Eigen::VectorXd> refined = {vec({1, 1, 500, 500, 500}), vec({2, 2, 500, 500, 500}),
                                                vec({3, 3, 500, 500, 500})};
  ModelFloorSettings s;
  s.unknown_fraction = 0.0;
  const ModelFloor f = make_model_floor(o, model, refined, s);
  // By hand: mean 2, sample variance 1, times 1 + 1/3 -> 4/3 per row. Leaving mesh 1 out: the
  // others' mean 2.5, variance 0.5 x 1.5 = 0.75, miss 1.5^2 = 2.25 per row: ratio 3 (mesh 3 the
  // same, mesh 2: 0). So sigma^2 = 4/3 x 3 = 4.
  EXPECT_NEAR(f.difference[0], 2.0, 1e-12);
  EXPECT_NEAR(f.sigma[0], 2.0, 1e-12);
  EXPECT_NEAR(f.sigma[1], 2.0, 1e-12);
  EXPECT_NEAR(f.record["channels"]["markers"]["leave_one_out_variance_scale"].get<double>(), 3.0, 1e-12);
  // Seeds that agree leave no scatter, and a calibration never shrinks the variance.
  for (Eigen::Index i = 2; i < 5; ++i) EXPECT_NEAR(f.sigma[i], 0.0, 1e-12);
  EXPECT_NEAR(f.record["channels"]["force"]["leave_one_out_variance_scale"].get<double>(), 1.0, 1e-12);
  EXPECT_THROW(make_model_floor(o, model, {vec({1, 2})}, s), pipeline::InternalError);
}

TEST(ModelFloor, OptionsAreChecked) {
  ModelFloorOptions o;
  EXPECT_NO_THROW(validate(o));
  o.mode = "fine";
  EXPECT_THROW(validate(o), pipeline::UsageError);
  o = {};
  o.correction = "scale";
  EXPECT_THROW(validate(o), pipeline::UsageError);
  o = {};
  o.meshes = 0;
  EXPECT_THROW(validate(o), pipeline::UsageError);
  o.meshes = 32;
  EXPECT_NO_THROW(validate(o));
  o.meshes = 33;
  EXPECT_THROW(validate(o), pipeline::UsageError);
  o = {};
  o.tet_ratio = 2.0;
  EXPECT_THROW(validate(o), pipeline::UsageError);
}

TEST(ResidualPValue, PerChannelFindsWhatTheWholeChiSquareDilutes) {
  // 1,000 marker rows at 0.8 sigma and 40 force rows at 1.5 sigma: the whole chi-square (872 on
  // 1,040) is at the noise, the force's own (90 on 40) is not.
  Observations o;
  const int n = 1040;
  o.values = Eigen::VectorXd::Zero(n);
  o.sigma = Eigen::VectorXd::Ones(n);
  Eigen::VectorXd r(n);
  for (int i = 0; i < n; ++i) {
    o.channel.push_back(i < 1000 ? "markers" : "force");
    r[i] = i < 1000 ? 0.8 : 1.5;
  }
  const double whole = residual_p_value(r, o, 0, false);
  EXPECT_NEAR(whole, chi_square_upper_tail(r.squaredNorm(), n), 1e-15);
  EXPECT_GT(whole, 0.5);
  const double per_channel = residual_p_value(r, o, 0, true);
  EXPECT_NEAR(per_channel, 2.0 * chi_square_upper_tail(40 * 2.25, 40), 1e-12);
  EXPECT_LT(per_channel, 1e-4);
}
