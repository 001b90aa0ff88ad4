// The screening's family-wise level against what is known of it in closed form (one candidate:
// alpha; copies of one signature: alpha; orthogonal signatures: Sidak's 1 - (1 - alpha)^(1/K); a
// one-sided candidate: 2 alpha, since half its null draws score zero), and its false-detection
// rate measured on fresh noise in the data rows, against Bonferroni's.
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/diagnosis/screening_level.hpp"

namespace prostasim::diagnosis {
namespace {

constexpr double kAlpha = 0.005;  // the screening's half of the 1 % family-wise level

EffectSpec two_sided(const std::string& name) { return {name, "a factor", {{"factor", 1.0, 0.1, 10.0, 1e-3, ""}}}; }
EffectSpec one_sided(const std::string& name) { return {name, "springs", {{"k", 0.0, 0.0, 5.0, 1e-3, ""}}}; }

std::vector<const EffectSpec*> pointers(const std::vector<EffectSpec>& specs) {
  std::vector<const EffectSpec*> out;
  for (const auto& s : specs) out.push_back(&s);
  return out;
}

// Unit columns in `rows` rows whose pairwise cosine is `correlation` (a common part and an own one).
std::vector<Eigen::MatrixXd> correlated_columns(int count, int rows, double correlation, double scale = 3.0) {
  std::vector<Eigen::MatrixXd> out;
  for (int k = 0; k < count; ++k) {
    Eigen::MatrixXd column = Eigen::MatrixXd::Zero(rows, 1);
    column(0, 0) = std::sqrt(correlation);
    column(1 + k, 0) = std::sqrt(1.0 - correlation);
    out.push_back(scale * column);  // the level does not depend on the signatures' size
  }
  return out;
}

double relative_error(double value, double expected) { return std::abs(value - expected) / expected; }

TEST(ScreeningLevel, OneCandidateIsHeldToTheWholeLevel) {
  const std::vector<EffectSpec> specs{two_sided("a")};
  const ScreeningLevel level = family_wise_screening_level(correlated_columns(1, 30, 0.0), pointers(specs), kAlpha);
  EXPECT_EQ(level.span_dimension, 1);
  EXPECT_DOUBLE_EQ(level.bonferroni_alpha, kAlpha);
  EXPECT_LT(relative_error(level.per_candidate_alpha, kAlpha), 0.12) << level.per_candidate_alpha;
}

TEST(ScreeningLevel, CopiesOfOneSignatureAreOneTest) {
  const std::vector<EffectSpec> specs{two_sided("a"), two_sided("b"), two_sided("c"), two_sided("d"), two_sided("e")};
  const ScreeningLevel level = family_wise_screening_level(correlated_columns(5, 30, 1.0), pointers(specs), kAlpha);
  EXPECT_EQ(level.span_dimension, 1);
  EXPECT_DOUBLE_EQ(level.bonferroni_alpha, kAlpha / 5.0);
  EXPECT_LT(relative_error(level.per_candidate_alpha, kAlpha), 0.12) << level.per_candidate_alpha;
}

TEST(ScreeningLevel, OrthogonalSignaturesGiveSidaksLevel) {
  const std::vector<EffectSpec> specs{two_sided("a"), two_sided("b"), two_sided("c"), two_sided("d"), two_sided("e")};
  const ScreeningLevel level = family_wise_screening_level(correlated_columns(5, 30, 0.0), pointers(specs), kAlpha);
  EXPECT_EQ(level.span_dimension, 5);
  const double sidak = 1.0 - std::pow(1.0 - kAlpha, 1.0 / 5.0);
  EXPECT_LT(relative_error(level.per_candidate_alpha, sidak), 0.15) << level.per_candidate_alpha << " vs " << sidak;
}

TEST(ScreeningLevel, AOneSidedCandidateIsHeldToTwiceTheLevel) {
  const std::vector<EffectSpec> specs{one_sided("springs")};
  const ScreeningLevel level = family_wise_screening_level(correlated_columns(1, 30, 0.0), pointers(specs), kAlpha);
  EXPECT_LT(relative_error(level.per_candidate_alpha, 2.0 * kAlpha), 0.12) << level.per_candidate_alpha;
}

// The level is estimated from draws of a fixed seed; other seeds scatter it little.
TEST(ScreeningLevel, OtherSeedsGiveNearlyTheSameLevel) {
  const std::vector<EffectSpec> specs{two_sided("a"), one_sided("b"), two_sided("c")};
  const auto columns = correlated_columns(3, 20, 0.6);
  const double level = family_wise_screening_level(columns, pointers(specs), kAlpha).per_candidate_alpha;
  for (const std::uint64_t seed : {1u, 2u, 3u}) {
    ScreeningLevelOptions options;
    options.seed = seed;
    const double other = family_wise_screening_level(columns, pointers(specs), kAlpha, options).per_candidate_alpha;
    EXPECT_NE(other, level) << "seed " << seed << " draws other noise";
    EXPECT_LT(relative_error(other, level), 0.12) << "seed " << seed << ": " << other << " against " << level;
  }
}

// Correlated candidates, one of them one-sided, with a two-parameter one among them; noise drawn
// in every data row with another generator. The exact level detects falsely at the family-wise
// rate, Bonferroni's at less: the power it leaves unspent.
TEST(ScreeningLevel, FalselyDetectsAtTheFamilyWiseRateOnFreshNoise) {
  const int rows = 40;
  std::vector<EffectSpec> specs{two_sided("a"), two_sided("b"), one_sided("c"), two_sided("d"), two_sided("e")};
  specs.push_back({"pair", "two parameters", {{"time_s", 1.0, 0.1, 10.0, 1e-3, ""}, {"fraction", 0.5, 0.0, 1.0, 1e-3, ""}}});
  std::vector<Eigen::MatrixXd> columns = correlated_columns(5, rows, 0.7);
  Eigen::MatrixXd pair = Eigen::MatrixXd::Zero(rows, 2);
  pair(0, 0) = 0.8, pair(7, 0) = 0.6, pair(1, 1) = 0.5, pair(8, 1) = 0.866;
  columns.push_back(pair);
  const double alpha = 0.05;  // large enough for the rate to be measured in a few thousand draws
  const ScreeningLevel level = family_wise_screening_level(columns, pointers(specs), alpha);
  EXPECT_GT(level.per_candidate_alpha, 1.5 * level.bonferroni_alpha);

  std::mt19937 random(7);
  std::normal_distribution<double> unit(0.0, 1.0);
  const int draws = 20000;
  int exact = 0, bonferroni = 0;
  for (int d = 0; d < draws; ++d) {
    Eigen::VectorXd noise(rows);
    for (int i = 0; i < rows; ++i) noise[i] = unit(random);
    double p_min = 1.0;
    for (std::size_t k = 0; k < specs.size(); ++k) {
      std::vector<std::string> held;
      const double score = feasible_score(columns[k], noise, specs[k], held);
      p_min = std::min(p_min, chi_square_upper_tail(score, static_cast<double>(specs[k].parameters.size())));
    }
    exact += p_min < level.per_candidate_alpha;
    bonferroni += p_min < level.bonferroni_alpha;
  }
  const double rate = static_cast<double>(exact) / draws;
  const double binomial_sd = std::sqrt(alpha * (1.0 - alpha) / draws);
  std::printf("false detections in %d draws: exact level %.4g: %.4f; Bonferroni %.4g: %.4f (alpha %.2f)\n", draws,
              level.per_candidate_alpha, rate, level.bonferroni_alpha, static_cast<double>(bonferroni) / draws, alpha);
  EXPECT_NEAR(rate, alpha, 4.0 * binomial_sd);
  EXPECT_LT(static_cast<double>(bonferroni) / draws, alpha - 4.0 * binomial_sd);
}

TEST(ScreeningLevel, RefusesMismatchedInput) {
  const std::vector<EffectSpec> specs{two_sided("a")};
  EXPECT_THROW(family_wise_screening_level({}, pointers(specs), kAlpha), std::invalid_argument);
  EXPECT_THROW(family_wise_screening_level(correlated_columns(1, 5, 0.0), pointers(specs), 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace prostasim::diagnosis
