// The diagnosis statistics on analytic forward models where the truth is known.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/pipeline/errors.hpp"

using namespace prostasim;
using namespace prostasim::diagnosis;

namespace {
constexpr int kPoints = 40;

double at(const EffectValues& values, const std::string& name, std::size_t i, double null_value) {
  const auto found = values.find(name);
  return found == values.end() ? null_value : found->second.at(i);
}

// Baseline y = x; candidate effects are smooth, distinguishable shapes over x in [0, 4].
Eigen::VectorXd forward(const EffectValues& values) {
  Eigen::VectorXd y(kPoints);
  for (int i = 0; i < kPoints; ++i) {
    const double x = 4.0 * i / (kPoints - 1);
    const double tau = at(values, "saturation", 1, 1.0);
    y[i] = x + at(values, "quadratic", 0, 0.0) * x * x + at(values, "offset", 0, 0.0) +
           at(values, "sine", 0, 0.0) * std::sin(2.0 * x) +
           at(values, "saturation", 0, 0.0) * (1.0 - std::exp(-x / tau));
  }
  return y;
}

std::vector<EffectSpec> candidates() {
  return {
      {"quadratic", "curvature", {{"a", 0.0, -1.0, 1.0, 1e-3, ""}}},
      {"offset", "constant shift", {{"b", 0.0, -5.0, 5.0, 1e-3, ""}}},
      {"sine", "oscillation", {{"c", 0.0, -2.0, 2.0, 1e-3, ""}}},
      {"saturation", "relaxing step", {{"amplitude", 0.0, -3.0, 3.0, 1e-3, ""}, {"tau", 1.0, 0.1, 5.0, 1e-3, ""}}},
  };
}

Observations observe(const EffectValues& truth, double sigma, unsigned seed) {
  std::mt19937 random(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  Observations observations;
  observations.values = forward(truth);
  for (int i = 0; i < kPoints; ++i) observations.values[i] += noise(random);
  observations.sigma = Eigen::VectorXd::Constant(kPoints, sigma);
  for (int i = 0; i < kPoints; ++i) observations.group.push_back(i / 5);
  return observations;
}
}  // namespace

TEST(Diagnosis, ChiSquareTailMatchesKnownValues) {
  EXPECT_NEAR(chi_square_upper_tail(3.841458820694124, 1), 0.05, 1e-9);
  EXPECT_NEAR(chi_square_upper_tail(2.0, 2), std::exp(-1.0), 1e-12);
}

TEST(Diagnosis, NamesAHiddenEffectAndFitsItsMagnitude) {
  for (unsigned seed = 1; seed <= 4; ++seed) {
    const auto result = diagnose(forward, observe({{"sine", {0.3}}}, 0.05, seed), candidates());
    ASSERT_FALSE(result.added_effects.empty()) << "seed " << seed;
    EXPECT_EQ(result.added_effects.front(), "sine") << "seed " << seed;
    EXPECT_NEAR(result.final_values.at("sine")[0], 0.3, 0.06) << "seed " << seed;
    EXPECT_EQ(result.added_effects.size(), 1u) << result.conclusion;
    EXPECT_GT(result.final_p_value, 0.01);
  }
}

TEST(Diagnosis, FitsATwoParameterNonlinearEffect) {
  const auto result = diagnose(forward, observe({{"saturation", {0.8, 2.0}}}, 0.02, 7), candidates());
  ASSERT_FALSE(result.added_effects.empty());
  EXPECT_EQ(result.added_effects.front(), "saturation") << result.conclusion;
  EXPECT_NEAR(result.final_values.at("saturation")[0], 0.8, 0.16);
  EXPECT_NEAR(result.final_values.at("saturation")[1], 2.0, 0.4);
}

TEST(Diagnosis, FindsTwoHiddenEffectsInTurn) {
  const auto result =
      diagnose(forward, observe({{"sine", {0.4}}, {"quadratic", {0.05}}}, 0.03, 11), candidates());
  ASSERT_EQ(result.added_effects.size(), 2u) << result.conclusion;
  EXPECT_TRUE((result.added_effects[0] == "sine" && result.added_effects[1] == "quadratic") ||
              (result.added_effects[0] == "quadratic" && result.added_effects[1] == "sine"));
}

TEST(Diagnosis, NegativeControlAddsNothing) {
  int false_positives = 0;
  for (unsigned seed = 100; seed < 120; ++seed) {
    const auto result = diagnose(forward, observe({}, 0.05, seed), candidates());
    false_positives += result.added_effects.empty() ? 0 : 1;
  }
  // Family-wise level 0.01 per diagnosis: 20 null trials should essentially never add anything.
  EXPECT_LE(false_positives, 1);
}

TEST(Diagnosis, RefusesTooFewObservationsAndBadNoise) {
  Observations few;
  few.values = Eigen::VectorXd::Zero(2);
  few.sigma = Eigen::VectorXd::Ones(2);
  few.group = {0, 1};
  EXPECT_THROW(diagnose(forward, few, candidates()), InputError);
  auto bad = observe({}, 0.05, 1);
  bad.sigma[3] = 0.0;
  EXPECT_THROW(diagnose(forward, bad, candidates()), InputError);
}
