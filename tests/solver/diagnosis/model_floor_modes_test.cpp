// The modal model floor (model_floor.hpp, form "modal") on a small synthetic case: refined
// meshes that differ by two smooth shared fields (a stiffer or softer draw of the force record,
// a pattern over the markers) plus a little independent scatter, as the refined meshes of the
// coarse phantom do.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <random>

#include <Eigen/Cholesky>

#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/diagnosis/model_floor.hpp"
#include "prostasim/pipeline/errors.hpp"

using namespace prostasim;
using namespace prostasim::diagnosis;

namespace {

constexpr int marker_rows = 30, force_rows = 20, rows = marker_rows + force_rows;

// Ten markers of three rows (sigma 1 mm) and a force record of 20 rows (sigma 20 mN) in five blocks.
Observations observations() {
  Observations o;
  o.values = Eigen::VectorXd::Zero(rows);
  o.sigma.resize(rows);
  for (int i = 0; i < rows; ++i) {
    const bool marker = i < marker_rows;
    o.sigma[i] = marker ? 1.0 : 20.0;
    o.group.push_back(marker ? 1 + i / 3 : -1 - (i - marker_rows) / 4);
    o.channel.emplace_back(marker ? "markers" : "force");
    o.labels.push_back("row " + std::to_string(i));
  }
  return o;
}

struct Case {
  Eigen::VectorXd base, model, shape_force, shape_markers;
};

Case make_case() {
  Case c;
  c.base.resize(rows), c.shape_force = Eigen::VectorXd::Zero(rows), c.shape_markers = Eigen::VectorXd::Zero(rows);
  for (int i = 0; i < marker_rows; ++i) {
    c.base[i] = 2.0 * std::sin(0.7 * i);
    c.shape_markers[i] = std::cos(0.45 * i);  // a pattern over the markers, ~0.7 mm RMS
  }
  for (int i = 0; i < force_rows; ++i) {
    const double t = (i + 1.0) / force_rows;
    c.base[marker_rows + i] = 4000.0 * t;
    c.shape_force[marker_rows + i] = 300.0 * t * t;  // a stiffer draw: 15 sigma at the end
  }
  c.model = c.base;
  c.model.tail(force_rows) *= 1.3;  // the coarse model is too stiff
  c.model.head(marker_rows).array() += 0.5;
  return c;
}

// A mesh draw: the two shared fields with unit-normal amplitudes plus independent scatter of
// 0.3 sigma per row.
Eigen::VectorXd draw(const Case& c, std::mt19937& random) {
  std::normal_distribution<double> unit(0.0, 1.0);
  Eigen::VectorXd r = c.base + unit(random) * c.shape_force + unit(random) * c.shape_markers;
  const Observations o = observations();
  for (int i = 0; i < rows; ++i) r[i] += 0.3 * o.sigma[i] * unit(random);
  return r;
}

ModelFloorSettings modal_settings() {
  ModelFloorSettings s;
  s.form = "modal";
  s.ratio_channels = {"force"};
  s.unknown_fraction = 0.1;
  return s;
}

ModelFloor modal_floor(const Observations& o, const Case& c, std::mt19937& random, int meshes = 4) {
  std::vector<Eigen::VectorXd> refined;
  for (int k = 0; k < meshes; ++k) refined.push_back(draw(c, random));
  return make_model_floor(o, c.model, refined, modal_settings());
}

// The floor's covariance, dense: diag(noise^2 + remainder^2) + U U^T.
Eigen::MatrixXd dense_covariance(const Observations& o, const ModelFloor& f) {
  Eigen::MatrixXd c = f.modes * f.modes.transpose();
  c.diagonal() += (o.sigma.array().square() + f.sigma.array().square()).matrix();
  return c;
}

// The chi-square the diagnosis computes: every judged row's (value - prediction) / sigma.
double judged_chi_square(const ModelFloor& f, const Observations& o, const Eigen::VectorXd& prediction) {
  const Observations j = f.judged(o);
  return (j.values - f.predict(prediction)).cwiseQuotient(j.sigma).squaredNorm();
}

}  // namespace

TEST(ModalModelFloor, ChiSquareOfTheModeRowsEqualsTheDenseCovariancesExactly) {
  std::mt19937 random(11);
  const Case c = make_case();
  Observations o = observations();
  o.values = draw(c, random);
  for (int i = 0; i < rows; ++i) o.values[i] += o.sigma[i] * std::normal_distribution<double>(0.0, 1.0)(random);
  const ModelFloor f = modal_floor(o, c, random);
  ASSERT_TRUE(f.modal());
  // Four mesh draws, a force scale, a marker scale, the difference.
  ASSERT_EQ(f.modes.cols(), 7);
  EXPECT_EQ(f.mode_names.front(), "mesh_draw_1");
  EXPECT_EQ(f.mode_names.back(), "difference");
  // Any prediction, e.g. a 5 % softer model: Woodbury, r^T C^-1 r.
  const Eigen::VectorXd prediction = 0.95 * c.model;
  const Eigen::VectorXd r = o.values - f.correct(prediction);
  const double dense = r.dot(dense_covariance(o, f).ldlt().solve(r));
  EXPECT_NEAR(judged_chi_square(f, o, prediction), dense, 1e-9 * dense);
  // The rows the diagnosis judges: the data, then one per mode in a group and channel of their own.
  const Observations j = f.judged(o);
  ASSERT_EQ(j.values.size(), rows + 7);
  EXPECT_EQ(j.channel.back(), "model_floor_modes");
  EXPECT_EQ(j.group.back(), -6);  // below the force blocks' -1..-5
  EXPECT_DOUBLE_EQ(j.sigma[rows + 6], 1.0);
  EXPECT_NEAR(j.sigma[0], std::sqrt(1.0 + f.sigma[0] * f.sigma[0]), 1e-12);
  // The corrected null is the refined mean; the modes at their amplitudes move it towards the data.
  EXPECT_NEAR((f.correct(c.model) - f.refined_mean).norm(), 0.0, 1e-9);
}

// The mode rows are priors on amplitudes fitted inside the prediction: data drawn from the
// floor's own covariance score chi-square(data rows) over the data and mode rows together, not
// chi-square(data rows + modes), and each channel its rows' count less their shares.
TEST(ModalModelFloor, TheModesPriorRowsAddNoDegreeOfFreedom) {
  std::mt19937 random(17);
  const Case c = make_case();
  const Observations o = observations();
  const ModelFloor f = modal_floor(o, c, random, 6);
  const Observations judged = f.judged(o);
  const auto modes = f.modes.cols();
  ASSERT_EQ(judged.fitted_share.size(), rows + modes);
  EXPECT_GE(judged.fitted_share.minCoeff(), 0.0);
  EXPECT_LE(judged.fitted_share.maxCoeff(), 1.0);
  EXPECT_NEAR(judged.fitted_share.sum(), static_cast<double>(modes), 1e-9);
  EXPECT_NEAR(degrees_of_freedom(judged, 0), rows, 1e-9);
  EXPECT_NEAR(degrees_of_freedom(judged, 2), rows - 2, 1e-9);
  // 400 data sets drawn from N(corrected null, C): the mean chi-square and each channel's.
  const Eigen::MatrixXd lower = dense_covariance(o, f).llt().matrixL();
  std::normal_distribution<double> unit(0.0, 1.0);
  const int draws = 400;
  double total = 0.0;
  std::map<std::string, double> per_channel, expected;
  for (Eigen::Index i = 0; i < judged.values.size(); ++i) expected[judged.channel[i]] += 1.0 - judged.fitted_share[i];
  for (int d = 0; d < draws; ++d) {
    Eigen::VectorXd z(rows);
    for (int i = 0; i < rows; ++i) z[i] = unit(random);
    Observations data = o;
    data.values = f.correct(c.model) + lower * z;
    ModelFloor g = f;
    g.observed = data.values;
    const Observations j = g.judged(data);
    const Eigen::VectorXd r = (j.values - g.predict(c.model)).cwiseQuotient(j.sigma);
    total += r.squaredNorm() / draws;
    for (Eigen::Index i = 0; i < r.size(); ++i) per_channel[j.channel[i]] += r[i] * r[i] / draws;
  }
  // The mean of chi-square(50) over 400 draws: 50 +- 0.5; with the mode rows counted, 50 + modes.
  EXPECT_NEAR(total, rows, 2.0) << "mode rows " << modes;
  std::cout << "mean chi-square of " << draws << " draws: " << total << " on " << rows << " data rows and " << modes
            << " modes\n";
  for (const auto& [channel, mean] : per_channel)
    EXPECT_NEAR(mean, expected.at(channel), 2.0 + 0.1 * expected.at(channel)) << channel;
  EXPECT_LT(expected.at("model_floor_modes"), 0.9 * modes);  // the modes' own rows are mostly fitted
}

// The remainder from the left-out meshes: the largest of their mean squares, or their mean.
TEST(ModalModelFloor, TheRemainderIsTheLargestOrTheMeanOfTheLeftOutMeshes) {
  const Case c = make_case();
  const Observations o = observations();
  std::mt19937 random(23);
  std::vector<Eigen::VectorXd> refined;
  for (int k = 0; k < 8; ++k) refined.push_back(draw(c, random));
  ModelFloorSettings largest = modal_settings(), mean = modal_settings();
  mean.remainder = "mean";
  const ModelFloor a = make_model_floor(o, c.model, refined, largest);
  const ModelFloor b = make_model_floor(o, c.model, refined, mean);
  EXPECT_EQ(b.record["remainder"], "mean");
  for (const char* channel : {"force", "markers"}) {
    double most = 0.0, sum = 0.0;
    for (const auto& left_out : a.record["leave_one_out"]) {
      const double r2 = std::pow(left_out["channels"][channel]["after_modes_rms_over_noise"].get<double>(), 2);
      most = std::max(most, r2);
      sum += r2 / 8.0;
    }
    EXPECT_NEAR(std::pow(a.record["channels"][channel]["remainder_sigma_over_noise"].get<double>(), 2), most, 1e-6 * most);
    EXPECT_NEAR(std::pow(b.record["channels"][channel]["remainder_sigma_over_noise"].get<double>(), 2), sum, 1e-6 * sum);
    EXPECT_LT(sum, 0.9 * most) << channel;
  }
}

TEST(ModalModelFloor, ALeftOutMeshDrawLiesWithinTheCalibratedFloorWhichIsFarBelowTheDiagonalOne) {
  std::mt19937 random(5);
  const Case c = make_case();
  const Observations o = observations();
  const ModelFloor f = modal_floor(o, c, random);
  // The remainder per row is of the order of the independent scatter (0.3 sigma), not of the
  // shared fields (15 sigma in the force).
  const double force_remainder = f.record["channels"]["force"]["remainder_sigma_over_noise"].get<double>();
  EXPECT_GT(force_remainder, 0.05);
  EXPECT_LT(force_remainder, 2.0);
  EXPECT_GT(f.record["channels"]["force"]["modes_sd_rms_over_noise"].get<double>(), 5.0);
  EXPECT_EQ(f.record["leave_one_out"].size(), 4u);
  // Ten new draws (data of a mesh the floor has not seen, with noise): each within the floor.
  double mean_chi_square = 0.0;
  for (int trial = 0; trial < 10; ++trial) {
    Observations data = o;
    data.values = draw(c, random);
    for (int i = 0; i < rows; ++i) data.values[i] += o.sigma[i] * std::normal_distribution<double>(0.0, 1.0)(random);
    ModelFloor g = f;
    g.observed = data.values;
    const double chi2 = judged_chi_square(g, data, c.model);
    EXPECT_GT(chi_square_upper_tail(chi2, rows), 1e-3) << trial << ": chi-square " << chi2;
    mean_chi_square += chi2 / 10.0;
  }
  EXPECT_LT(mean_chi_square, 1.6 * rows);
  // Without the modes (the same draws against the noise alone) they are far outside it.
  Observations data = o;
  data.values = draw(c, random);
  EXPECT_GT((data.values - f.refined_mean).cwiseQuotient(o.sigma).squaredNorm(), 3.0 * rows);
}

TEST(ModalModelFloor, APureModeDrawIsAbsorbedAndAnEffectOrthogonalToTheModesIsNot) {
  std::mt19937 random(3);
  const Case c = make_case();
  Observations o = observations();
  ModelFloor f = modal_floor(o, c, random);
  const Eigen::VectorXd sd = (o.sigma.array().square() + f.sigma.array().square()).sqrt().matrix();
  // Absorbed: the refined mean plus two prior sd of the force-scale mode.
  const Eigen::Index scale = std::find(f.mode_names.begin(), f.mode_names.end(), "force_scale") - f.mode_names.begin();
  ASSERT_LT(scale, f.modes.cols());
  o.values = f.refined_mean + 2.0 * f.modes.col(scale);
  f.observed = o.values;
  const Eigen::VectorXd before = (o.values - f.correct(c.model)).cwiseQuotient(sd);
  const Eigen::VectorXd after = (o.values - f.predict(c.model).head(rows)).cwiseQuotient(sd);
  EXPECT_GT(before.squaredNorm(), 100.0);
  EXPECT_LT(after.squaredNorm(), 0.05 * before.squaredNorm());
  EXPECT_LT(judged_chi_square(f, o, c.model), chi_square_upper_quantile(0.01, rows));
  // Not absorbed: an effect's signature orthogonal to every mode in the floor's metric (a bump
  // in the middle of the force record and a shift of one marker, the modes projected out).
  Eigen::VectorXd effect = Eigen::VectorXd::Zero(rows);
  effect.segment(marker_rows + 8, 4).setConstant(400.0);
  effect.segment(6, 3).setConstant(4.0);
  const Eigen::VectorXd w2 = sd.array().square().inverse().matrix();
  const Eigen::MatrixXd metric = f.modes.transpose() * w2.asDiagonal() * f.modes;
  effect -= f.modes * metric.ldlt().solve(f.modes.transpose() * w2.asDiagonal() * effect);
  o.values = f.refined_mean + effect;
  f.observed = o.values;
  const Eigen::VectorXd predicted = f.predict(c.model);
  EXPECT_LT(predicted.tail(f.modes.cols()).norm(), 1e-9);  // the modes take none of it
  const double chi2 = judged_chi_square(f, o, c.model);
  EXPECT_NEAR(chi2, effect.cwiseQuotient(sd).squaredNorm(), 1e-9 * chi2);
  EXPECT_LT(chi_square_upper_tail(chi2, rows), 1e-6) << "chi-square " << chi2 << ", remainder " << f.sigma.transpose();
  // The diagonal floor of the same meshes is wide enough for the mesh draw row by row, and the
  // same effect hides in it.
  ModelFloorSettings diagonal = modal_settings();
  diagonal.form = "diagonal";
  std::mt19937 again(3);
  std::vector<Eigen::VectorXd> refined;
  for (int k = 0; k < 4; ++k) refined.push_back(draw(c, again));
  const ModelFloor d = make_model_floor(o, c.model, refined, diagonal);
  EXPECT_FALSE(d.modal());
  EXPECT_EQ(d.predict(c.model).size(), rows);
  const Observations widened = d.judged(o);
  EXPECT_EQ(widened.values.size(), rows);
  const double diagonal_chi2 = (o.values - d.predict(c.model)).cwiseQuotient(widened.sigma).squaredNorm();
  EXPECT_GT(chi_square_upper_tail(diagonal_chi2, rows), 0.01) << "chi-square " << diagonal_chi2 << " (modal " << chi2 << ")";
}

TEST(ModalModelFloor, NeedsThreeMeshesAndAKnownForm) {
  ModelFloorOptions o;
  o.mode = "refined";
  o.form = "modal";
  EXPECT_NO_THROW(validate(o));
  o.meshes = 2;
  EXPECT_THROW(validate(o), pipeline::UsageError);
  o = {};
  o.form = "modes";
  EXPECT_THROW(validate(o), pipeline::UsageError);
  o = {};
  o.remainder = "median";
  EXPECT_THROW(validate(o), pipeline::UsageError);
  std::mt19937 random(1);
  const Case c = make_case();
  EXPECT_THROW(modal_floor(observations(), c, random, 2), pipeline::UsageError);
}

namespace {

// Mesh draws made of more smooth fields than there are meshes (30 over 400 marker rows and 40
// force rows, unit-normal amplitudes), as the refined meshes of the phantom are: a few meshes'
// modes cannot span them, so a new draw scores far above chi-square(1) along a direction inside.
struct ManyFields {
  static constexpr int markers = 400, forces = 40, n = markers + forces;
  Observations o;
  Eigen::VectorXd base, model;
  std::vector<Eigen::VectorXd> fields;
  ManyFields() {
    o.values = Eigen::VectorXd::Zero(n);
    o.sigma.resize(n);
    base.resize(n);
    for (int i = 0; i < n; ++i) {
      const bool marker = i < markers;
      o.sigma[i] = marker ? 1.0 : 20.0;
      o.group.push_back(marker ? 1 + i / 50 : -1 - (i - markers) / 8);
      o.channel.emplace_back(marker ? "markers" : "force");
      base[i] = marker ? 2.0 * std::sin(0.07 * i) : 100.0 * (i - markers + 1);
    }
    model = base * 1.2;
    for (int k = 0; k < 30; ++k) {
      Eigen::VectorXd f(n);
      for (int i = 0; i < n; ++i)
        f[i] = i < markers ? 0.3 * std::cos(0.011 * (k + 1) * i + k) : 30.0 * std::sin(0.09 * (k + 1) * (i - markers + 1));
      fields.push_back(f);
    }
  }
  Eigen::VectorXd draw(std::mt19937& random) const {
    std::normal_distribution<double> unit(0.0, 1.0);
    Eigen::VectorXd r = base;
    for (const auto& f : fields) r += unit(random) * f;
    for (int i = 0; i < n; ++i) r[i] += 0.2 * o.sigma[i] * unit(random);
    return r;
  }
};

// The mean over fresh mesh draws of their 1-dof score along d against the floor's dense covariance.
double mean_score_along(const ManyFields& m, const ModelFloor& f, const Eigen::VectorXd& d, std::mt19937& random) {
  const Eigen::LDLT<Eigen::MatrixXd> c(dense_covariance(m.o, f));
  const Eigen::VectorXd w = c.solve(d);
  double sum = 0.0;
  const int draws = 300;
  for (int k = 0; k < draws; ++k) sum += std::pow(w.dot(m.draw(random) - f.refined_mean), 2) / w.dot(d);
  return sum / draws;
}

}  // namespace

TEST(ModalModelFloor, AlongCandidatesCalibratesANewDrawsScoreAlongEachDirection) {
  std::mt19937 random(5);
  const ManyFields m;
  std::vector<Eigen::VectorXd> refined;
  for (int k = 0; k < 8; ++k) refined.push_back(m.draw(random));
  ModelFloor f = make_model_floor(m.o, m.model, refined, modal_settings());
  // A direction inside the draws' fields, and one of zero size.
  const Eigen::VectorXd inside = m.fields[7] + m.fields[19];
  const double before = mean_score_along(m, f, inside, random);
  const Eigen::Index modes_before = f.modes.cols();
  calibrate_floor_along(f, m.o, {{"inside", inside}, {"nothing", Eigen::VectorXd::Zero(ManyFields::n)}});
  const double after = mean_score_along(m, f, inside, random);
  // Measured: 6.6 before, 1.1 after.
  EXPECT_GT(before, 3.0);  // eight meshes do not pin the variance along it
  EXPECT_LT(after, 2.0);
  EXPECT_GT(after, 0.3);  // and not much wider than it needs: a right covariance gives 1
  EXPECT_NE(std::find(f.mode_names.begin(), f.mode_names.end(), "along_inside"), f.mode_names.end());
  EXPECT_EQ(std::find(f.mode_names.begin(), f.mode_names.end(), "along_nothing"), f.mode_names.end());
  EXPECT_EQ(f.modes.cols(), modes_before + 1);
  EXPECT_EQ(f.mode_gain.rows(), f.modes.cols());
  ASSERT_TRUE(f.record.contains("along_candidates"));
  // The judged chi-square is still the dense covariance's, with the new mode.
  Observations data = m.o;
  data.values = m.draw(random);
  ModelFloor g = make_model_floor(data, m.model, refined, modal_settings());
  calibrate_floor_along(g, data, {{"inside", inside}});
  const Eigen::VectorXd r = data.values - g.correct(m.model);
  const double dense = r.dot(Eigen::LDLT<Eigen::MatrixXd>(dense_covariance(data, g)).solve(r));
  EXPECT_NEAR(judged_chi_square(g, data, m.model), dense, 1e-9 * dense);
  // Without modes it is a usage error.
  ModelFloor diagonal;
  EXPECT_THROW(calibrate_floor_along(diagonal, m.o, {{"inside", inside}}), pipeline::UsageError);
}

// Sized to the largest left-out score, the floor along a direction is wider than the mean's and
// covers a fresh draw's tail: on these Gaussian fields (eight meshes) no fresh draw of 300 scores
// above chi-square(1)'s 0.999 quantile, and the mean score falls below the mean-sized floor's.
TEST(ModalModelFloor, AlongSizedToTheLargestLeftOutScoreCoversTheTail) {
  std::mt19937 random(5);
  const ManyFields m;
  std::vector<Eigen::VectorXd> refined;
  for (int k = 0; k < 8; ++k) refined.push_back(m.draw(random));
  const Eigen::VectorXd inside = m.fields[7] + m.fields[19];
  ModelFloor by_mean = make_model_floor(m.o, m.model, refined, modal_settings());
  ModelFloor by_largest = by_mean;
  calibrate_floor_along(by_mean, m.o, {{"inside", inside}});
  calibrate_floor_along(by_largest, m.o, {{"inside", inside}}, "largest");
  EXPECT_EQ(by_largest.record.at("along_candidates").at("size"), "largest");
  std::mt19937 same(11), again(11);
  const double mean_sized = mean_score_along(m, by_mean, inside, same);
  const double largest_sized = mean_score_along(m, by_largest, inside, again);
  EXPECT_LT(largest_sized, 0.8 * mean_sized);  // measured 0.45 against 1.10
  EXPECT_GT(largest_sized, 0.05);  // wider, not unbounded
  const Eigen::LDLT<Eigen::MatrixXd> c(dense_covariance(m.o, by_largest));
  const Eigen::VectorXd w = c.solve(inside);
  const Eigen::LDLT<Eigen::MatrixXd> c_mean(dense_covariance(m.o, by_mean));
  const Eigen::VectorXd w_mean = c_mean.solve(inside);
  int above = 0, above_95 = 0, above_95_mean = 0;  // the same draws under both floors
  for (int k = 0; k < 300; ++k) {
    const Eigen::VectorXd draw = m.draw(random);
    const double score = std::pow(w.dot(draw - by_largest.refined_mean), 2) / w.dot(inside);
    above += score > 10.83;
    above_95 += score > 3.84;
    above_95_mean += std::pow(w_mean.dot(draw - by_mean.refined_mean), 2) / w_mean.dot(inside) > 3.84;
  }
  EXPECT_EQ(above, 0);
  // Beyond chi-square(1)'s 0.95 quantile: measured 9 of the 300 draws under the mean-sized floor,
  // 1 under this one.
  EXPECT_GE(above_95_mean, 5);
  EXPECT_LT(3 * above_95, above_95_mean) << above_95 << " against " << above_95_mean << " of 300";
  EXPECT_THROW(calibrate_floor_along(by_mean, m.o, {{"inside", inside}}, "median"), pipeline::UsageError);
}
