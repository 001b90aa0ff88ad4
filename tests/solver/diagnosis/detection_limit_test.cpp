// Detection limits against their definition: an effect drawn at the limit for a power is detected
// at that rate, in data whose truth is known (an analytic forward model and Gaussian noise).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "prostasim/diagnosis/detection_limit.hpp"
#include "prostasim/diagnosis/diagnosis.hpp"

using namespace prostasim::diagnosis;

namespace {
constexpr int kPoints = 40;
constexpr double kSigma = 0.05;

double at(const EffectValues& values, const std::string& name, double null_value) {
  const auto found = values.find(name);
  return found == values.end() ? null_value : found->second.at(0);
}

// y = x plus three candidate shapes over x in [0, 4]; "gain" multiplies the whole response (its
// null is 1, like an organ's stiffness factor), the sine is nearly orthogonal to it.
Eigen::VectorXd forward(const EffectValues& values) {
  Eigen::VectorXd y(kPoints);
  for (int i = 0; i < kPoints; ++i) {
    const double x = 4.0 * i / (kPoints - 1);
    y[i] = at(values, "gain", 1.0) * x + at(values, "sine", 0.0) * std::sin(2.0 * x) +
           at(values, "offset", 0.0);
  }
  return y;
}

std::vector<EffectSpec> candidates() {
  return {{"gain", "scale", {{"factor", 1.0, 0.2, 5.0, 1e-3, ""}}},
          {"sine", "oscillation", {{"c", 0.0, -2.0, 2.0, 1e-3, ""}}},
          {"offset", "constant shift", {{"b", 0.0, -5.0, 5.0, 1e-3, ""}}}};
}

// The truth's prediction plus Gaussian noise, in groups of five rows.
Observations noisy(Eigen::VectorXd values, std::mt19937& random) {
  std::normal_distribution<double> noise(0.0, kSigma);
  for (Eigen::Index i = 0; i < values.size(); ++i) values[i] += noise(random);
  Observations o;
  o.values = values;
  o.sigma = Eigen::VectorXd::Constant(values.size(), kSigma);
  for (Eigen::Index i = 0; i < values.size(); ++i) o.group.push_back(static_cast<int>(i / 5));
  return o;
}

// The one candidate of the saturating springs models below (k: null 0, typical 0.5) and how their
// tests diagnose: one round, each candidate's score test past the noise.
std::vector<EffectSpec> springs_candidate() { return {{"springs", "saturating", {{"k", 0.0, 0.0, 5.0, 1e-3, "", 0.5}}}}; }
DiagnosisOptions one_round_past_the_noise() {
  DiagnosisOptions options;
  options.max_rounds = 1;
  options.screen_past_noise = true;
  return options;
}
// The noncentrality of a springs model's signature at k.
double springs_noncentrality(const ForwardModel& model, double k) {
  return ((model({{"springs", {k}}}) - model({})) / kSigma).squaredNorm();
}

const DetectionLimit& limit_of(const DiagnosisResult& result, const std::string& effect, double power) {
  for (const auto& d : result.detection_limits.at(effect))
    if (d.power == power) return d;
  throw std::runtime_error("no limit at that power");
}
}  // namespace

TEST(DetectionLimit, TheNoncentralityGivesThePowerAskedFor) {
  for (const int dof : {1, 2, 40})
    for (const double power : {0.5, 0.9}) {
      const double lambda = noncentrality_for_power(dof, 0.001, power);
      EXPECT_NEAR(detection_probability(lambda, dof, 0.001), power, 1e-6) << dof << " dof";
    }
  // One dof: the test fires when |z + sqrt(lambda)| > z_crit; at half power sqrt(lambda) is z_crit
  // less the other tail's negligible share (z_crit 3.2905 at alpha 0.001).
  EXPECT_NEAR(std::sqrt(noncentrality_for_power(1, 0.001, 0.5)), 3.2905, 1e-3);
  EXPECT_ANY_THROW(noncentrality_for_power(1, 0.5, 0.4));
}

// For both deciding tests (the residual test alone, and the candidates' score tests past the
// noise) a gain factor drawn at the reported limit is detected at the limit's power.
TEST(DetectionLimit, AnEffectDrawnAtTheLimitIsNamedAtItsPower) {
  double residual_test_shift = 0.0;
  for (const bool past_noise : {false, true}) {
    DiagnosisOptions options;
    options.screen_past_noise = past_noise;
    options.max_rounds = 1;
    std::mt19937 random(11);
    const DiagnosisResult null_result = diagnose(forward, noisy(forward({}), random), candidates(), options);
    ASSERT_TRUE(null_result.added_effects.empty()) << null_result.conclusion;
    const DiagnosisResult& round = null_result;
    ASSERT_EQ(round.detection_limits.size(), 3u) << "every candidate gets its limits";
    EXPECT_NE(round.detection_test.find(past_noise ? "score test" : "residual test"), std::string::npos)
        << round.detection_test;
    for (const double power : {0.5, 0.9}) {
      const DetectionLimit& d = limit_of(round, "gain", power);
      ASSERT_TRUE(std::isfinite(d.upper_value) && std::isfinite(d.lower_value));
      EXPECT_NEAR(d.upper_value - 1.0, 1.0 - d.lower_value, 1e-12);
      constexpr int kDraws = 200;
      int named = 0, detected = 0;
      for (int draw = 0; draw < kDraws; ++draw) {
        const auto result = diagnose(forward, noisy(forward({{"gain", {d.upper_value}}}), random), candidates(), options);
        detected += !result.added_effects.empty();
        named += !result.added_effects.empty() && result.added_effects.front() == "gain";
      }

      const double rate = static_cast<double>(detected) / kDraws;
      // Binomial sd at 200 draws: 0.035 at half power, 0.021 at 90 %; the bounds are over 3 sd.
      // The limit is for detection: near it the offset, correlated with the gain, is sometimes
      // named instead (the data cannot tell them apart that close), so named-first is lower.
      EXPECT_NEAR(rate, power, power == 0.5 ? 0.12 : 0.075)
          << (past_noise ? "score test" : "residual test") << ": factor " << d.upper_value << " (limit at power "
          << power << ") detected in " << detected << " of " << kDraws;
      EXPECT_GE(named, 0.75 * detected);
      std::cout << (past_noise ? "score test" : "residual test") << ", power " << power << ": factor "
                << d.upper_value << " detected in " << detected << "/" << kDraws << ", named first in " << named
                << "\n";
    }
    // A one-parameter score test sees smaller effects than the residual test over 40 rows.
    if (past_noise) EXPECT_LT(limit_of(round, "gain", 0.5).shift, 0.8 * residual_test_shift);
    else residual_test_shift = limit_of(round, "gain", 0.5).shift;
  }
}

TEST(DetectionLimit, AParameterWithoutASignatureIsNotDetectableAlone) {
  const EffectSpec spec{"relaxation", "two parameters", {{"time_s", 1.0, 0.1, 10.0, 1e-3, ""}, {"fraction", 0.0, 0.0, 1.0, 1e-3, ""}}};
  const Eigen::Vector2d per_unit(0.0, 20.0);
  const auto limits = detection_limits(per_unit, spec, {2, 0.01}, {0.5});
  ASSERT_EQ(limits.size(), 2u);
  EXPECT_TRUE(std::isinf(limits[0].shift));
  EXPECT_TRUE(std::isnan(limits[0].lower_value) && std::isnan(limits[0].upper_value));
  EXPECT_NEAR(limits[1].shift, std::sqrt(noncentrality_for_power(2, 0.01, 0.5) / 20.0), 1e-12);
  EXPECT_TRUE(std::isnan(limits[1].lower_value)) << "the fraction cannot go below its null bound";
  EXPECT_NEAR(limits[1].upper_value, limits[1].shift, 1e-12);
}

namespace {
// A saturating effect (like boundary springs: the first stiffness does most): y = x + A (1 -
// exp(-k / 0.25)) sin(2x) with A = 0.045, null k = 0, typical 0.5, so its tangent at the null is 2.3 times its
// secant to the typical value.
Eigen::VectorXd saturating(const EffectValues& values) {
  Eigen::VectorXd y(kPoints);
  const double k = at(values, "springs", 0.0);
  for (int i = 0; i < kPoints; ++i) {
    const double x = 4.0 * i / (kPoints - 1);
    y[i] = x + 0.045 * (1.0 - std::exp(-k / 0.25)) * std::sin(2.0 * x);
  }
  return y;
}
}  // namespace

// The limit of a saturating effect comes from the secant to its typical value: detected at least
// at the power asked for, where the tangent alone would promise detection of far smaller values.
TEST(DetectionLimit, ASaturatingEffectIsJudgedByItsSecant) {
  const std::vector<EffectSpec> specs = springs_candidate();
  const DiagnosisOptions options = one_round_past_the_noise();
  std::mt19937 random(5);
  const auto observe_with = [&](double k) { return noisy(saturating({{"springs", {k}}}), random); };
  const DiagnosisResult null_result = diagnose(saturating, observe_with(0.0), specs, options);
  const DetectionLimit& d = limit_of(null_result, "springs", 0.9);
  // The secant: the signature at 0.5 is 0.045 (1 - e^-2) sin(2x).
  const double secant_per_unit = springs_noncentrality(saturating, 0.5) / 0.25;
  // Its 90 % limit lies past the typical value, where the secant is measured again: the limit is
  // further out than the typical secant says, and its own signature has the noncentrality needed.
  EXPECT_GT(d.shift, std::sqrt(d.noncentrality_needed / secant_per_unit));
  EXPECT_NEAR(springs_noncentrality(saturating, d.upper_value), d.noncentrality_needed, 0.02 * d.noncentrality_needed);
  int detected = 0;
  for (int draw = 0; draw < 100; ++draw)
    detected += !diagnose(saturating, observe_with(d.upper_value), specs, options).added_effects.empty();
  EXPECT_GE(detected, 85) << "k " << d.upper_value << " detected in " << detected << " of 100";
  std::cout << "k " << d.upper_value << " detected in " << detected << " of 100\n";
  // The tangent at the null (d/dk of 0.045 (1 - e^-k/0.25) is 0.18) would promise detection at
  // less than half of that, where the effect is seen far less often.
  double tangent_per_unit = 0.0;
  for (int i = 0; i < kPoints; ++i) tangent_per_unit += std::pow(0.18 * std::sin(2.0 * 4.0 * i / (kPoints - 1)) / kSigma, 2);
  const double tangent_limit = std::sqrt(d.noncentrality_needed / tangent_per_unit);
  EXPECT_LT(tangent_limit, 0.6 * d.shift);
  int detected_at_tangent = 0;
  for (int draw = 0; draw < 100; ++draw)
    detected_at_tangent += !diagnose(saturating, observe_with(tangent_limit), specs, options).added_effects.empty();
  EXPECT_LT(detected_at_tangent, 70) << "k " << tangent_limit;
  std::cout << "tangent's limit k " << tangent_limit << " detected in " << detected_at_tangent << " of 100\n";
}

namespace {
// Springs that saturate slowly, as the default phantom's boundary springs do: y = x + B g(k) sin(2x)
// with g(k) = k / (1 + k), null 0, typical 0.5 (g(0.5) / 0.5 = 0.67, g(1) / 1 = 0.5: the signature
// per unit goes on falling past the typical value; the phantom's: 0.62 of the typical secant at
// 1 kPa/mm). B = 0.07 puts the 90 % limit of the score test far past the typical value.
Eigen::VectorXd slowly_saturating(const EffectValues& values) {
  Eigen::VectorXd y(kPoints);
  const double k = at(values, "springs", 0.0);
  for (int i = 0; i < kPoints; ++i) {
    const double x = 4.0 * i / (kPoints - 1);
    y[i] = x + 0.07 * k / (1.0 + k) * std::sin(2.0 * x);
  }
  return y;
}
}  // namespace

// A limit past the typical value is not extrapolated from the typical secant (which promised 90 %
// at k 0.97, where the springs are seen about 60 % of the time) but measured where it lies.
TEST(DetectionLimit, ALimitPastTheTypicalValueIsMeasuredThere) {
  const std::vector<EffectSpec> specs = springs_candidate();
  const DiagnosisOptions options = one_round_past_the_noise();
  std::mt19937 random(7);
  const auto observe_with = [&](double k) { return noisy(slowly_saturating({{"springs", {k}}}), random); };
  const DiagnosisResult null_result = diagnose(slowly_saturating, observe_with(0.0), specs, options);
  ASSERT_TRUE(null_result.added_effects.empty()) << null_result.conclusion;
  const DetectionLimit& d = limit_of(null_result, "springs", 0.9);
  const auto noncentrality = [](double k) { return springs_noncentrality(slowly_saturating, k); };
  const double typical_secant_limit = std::sqrt(d.noncentrality_needed / (noncentrality(0.5) / 0.25));
  // g(k) = c with c^2 = noncentrality needed / |0.07 sin(2x) / sigma|^2: c 0.648, k = c / (1 - c) = 1.84.
  EXPECT_NEAR(noncentrality(d.upper_value), d.noncentrality_needed, 0.02 * d.noncentrality_needed);
  EXPECT_GT(d.upper_value, 1.6 * typical_secant_limit) << "the typical secant's " << typical_secant_limit;
  int detected = 0, detected_at_typical_secant = 0;
  for (int draw = 0; draw < 100; ++draw) {
    detected += !diagnose(slowly_saturating, observe_with(d.upper_value), specs, options).added_effects.empty();
    detected_at_typical_secant +=
        !diagnose(slowly_saturating, observe_with(typical_secant_limit), specs, options).added_effects.empty();
  }
  EXPECT_GE(detected, 82) << "k " << d.upper_value << " detected in " << detected << " of 100";
  EXPECT_LT(detected_at_typical_secant, 75) << "k " << typical_secant_limit;
  std::cout << "k " << d.upper_value << " detected in " << detected << " of 100; the typical secant's limit k "
            << typical_secant_limit << " in " << detected_at_typical_secant << " of 100\n";
  // The 50 % limit (k 0.67 by the typical secant) is measured where it lies too.
  const DetectionLimit& half = limit_of(null_result, "springs", 0.5);
  EXPECT_NEAR(noncentrality(half.upper_value), half.noncentrality_needed, 0.02 * half.noncentrality_needed);
  EXPECT_LT(half.upper_value, d.upper_value);
}
