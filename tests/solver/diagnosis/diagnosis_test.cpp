// The diagnosis statistics on analytic forward models where the truth is known.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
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

TEST(Diagnosis, TheThreadCountDoesNotChangeTheResult) {
  // Forward runs on several threads (screening columns, Jacobian columns, the fits of a round)
  // are collected in a fixed order: the same bytes as one thread.
  const Observations observations = observe({{"sine", {0.4}}, {"quadratic", {0.05}}}, 0.03, 11);
  DiagnosisOptions serial;
  DiagnosisOptions parallel;
  parallel.threads = 4;
  const auto one = diagnose(forward, observations, candidates(), serial);
  const auto four = diagnose(forward, observations, candidates(), parallel);
  EXPECT_EQ(to_json(one).dump(), to_json(four).dump());
  EXPECT_EQ(one.forward_evaluations, four.forward_evaluations);
  EXPECT_EQ(one.added_effects.size(), 2u) << one.conclusion;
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

// An offset of 0.7 sigma: noncentrality ~20 in one direction, spread over 40 rows. The residual
// test (40 dof) notices it in about 40 % of the draws, the offset's own score (1 dof, at a
// quarter of the level per candidate) in about 75 %, so with screen_past_noise it is named more
// often (measured 14/20 against 8/20); on null data the option still adds nothing (its two tests
// share the family-wise level: 0/20).
TEST(Diagnosis, ScreeningPastTheNoiseFindsWhatTheResidualTestDilutes) {
  DiagnosisOptions past;
  past.screen_past_noise = true;
  int plain_named = 0, past_named = 0, past_false = 0;
  for (unsigned seed = 200; seed < 220; ++seed) {
    const Observations o = observe({{"offset", {0.7 * 0.05}}}, 0.05, seed);
    const auto plain = diagnose(forward, o, candidates());
    const auto screened = diagnose(forward, o, candidates(), past);
    plain_named += !plain.added_effects.empty() && plain.added_effects.front() == "offset";
    past_named += !screened.added_effects.empty() && screened.added_effects.front() == "offset";
  }
  for (unsigned seed = 300; seed < 320; ++seed)
    past_false += diagnose(forward, observe({}, 0.05, seed), candidates(), past).added_effects.empty() ? 0 : 1;
  std::cout << "offset 0.7 sigma named: plain " << plain_named << "/20, screening past the noise " << past_named
            << "/20; nulls with it: " << past_false << "/20 name something\n";
  EXPECT_LE(plain_named, 10);
  EXPECT_GE(past_named, 12);
  EXPECT_GE(past_named, plain_named + 4);
  EXPECT_LE(past_false, 1);
}

// Screening past the noise adds effects on their own score tests, so after two small real effects
// the residual without either is "at the noise": the backward step must judge an earlier effect
// by what its removal costs (the chi-square rise), not by the residual test the screen went past.
// An offset of 0.7 sigma (a rise of ~20 on 40 rows) and a sine of 0.8 sigma (~13): both are
// named and neither is removed.
TEST(Diagnosis, PastTheNoiseTheBackwardStepKeepsAnEffectWhoseRemovalTheDataRefuse) {
  DiagnosisOptions past;
  past.screen_past_noise = true;
  int both = 0;
  for (unsigned seed = 400; seed < 410; ++seed) {
    const Observations o = observe({{"offset", {0.7 * 0.05}}, {"sine", {0.8 * 0.05}}}, 0.05, seed);
    const auto result = diagnose(forward, o, candidates(), past);
    EXPECT_TRUE(result.removed_effects.empty()) << "seed " << seed << ": " << result.conclusion;
    both += result.final_values.count("offset") && result.final_values.count("sine");
  }
  std::cout << "offset 0.7 sigma and sine 0.8 sigma both in the final model: " << both << "/10\n";
  EXPECT_GE(both, 6);  // measured 7; 3 when the residual test decided the backward step
}

// A stand-in for two real effects: "blend" makes most of a sine 0.4 and a quadratic 0.05 at once
// (plus a shape of its own), so it explains more than either alone and is named first; the two
// real ones follow in rounds 2 and 3, and once both are in, blend ends at its null. The backward
// step refits the model without it and removes it; without the step it stays.
Eigen::VectorXd forward_with_blend(const EffectValues& values) {
  Eigen::VectorXd y = forward(values);
  const double blend = at(values, "blend", 0, 0.0);
  for (int i = 0; i < kPoints; ++i) {
    const double x = 4.0 * i / (kPoints - 1);
    y[i] += blend * (0.4 * std::sin(2.0 * x) + 0.05 * x * x + 0.1 * std::cos(3.0 * x));
  }
  return y;
}

TEST(Diagnosis, TheBackwardStepRemovesAStandInTheRealEffectsMadeUnneeded) {
  std::vector<EffectSpec> library = candidates();
  library.push_back({"blend", "sine and quadratic together", {{"k", 0.0, -3.0, 3.0, 1e-3, ""}}});
  auto observations = [](unsigned seed) {
    Observations o = observe({{"sine", {0.4}}, {"quadratic", {0.05}}}, 0.03, seed);
    return o;
  };
  DiagnosisOptions forward_only;
  forward_only.backward_step = false;
  for (unsigned seed : {11u, 12u, 13u}) {
    const Observations o = observations(seed);
    const auto kept = diagnose(forward_with_blend, o, library, forward_only);
    const auto result = diagnose(forward_with_blend, o, library);
    ASSERT_EQ(kept.added_effects.size(), 3u) << "seed " << seed << ": " << kept.conclusion;
    EXPECT_EQ(kept.added_effects.front(), "blend") << "seed " << seed;
    EXPECT_TRUE(kept.removed_effects.empty());
    ASSERT_EQ(result.removed_effects, std::vector<std::string>{"blend"}) << "seed " << seed << ": " << result.conclusion;
    ASSERT_EQ(result.added_effects.size(), 2u) << result.conclusion;
    EXPECT_EQ(result.final_values.count("blend"), 0u);
    EXPECT_NEAR(result.final_values.at("sine")[0], 0.4, 0.03) << "seed " << seed;
    EXPECT_NEAR(result.final_values.at("quadratic")[0], 0.05, 0.005) << "seed " << seed;
    EXPECT_GT(result.final_p_value, 0.01) << result.conclusion;
    // The step is recorded where it happened: in the round that added the last real effect.
    const auto& last = result.rounds.back().winner.empty() ? result.rounds[result.rounds.size() - 2]
                                                           : result.rounds.back();
    const auto removed = std::find_if(last.backward.begin(), last.backward.end(),
                                      [](const BackwardStep& b) { return b.removed; });
    ASSERT_NE(removed, last.backward.end());
    EXPECT_EQ(removed->effect, "blend");
    EXPECT_NE(result.conclusion.find("removed by the backward step"), std::string::npos) << result.conclusion;
  }
  // Two real effects found in turn are both kept: each one's removal is refused by the data.
  const auto two = diagnose(forward, observations(11), candidates());
  EXPECT_EQ(two.added_effects.size(), 2u) << two.conclusion;
  EXPECT_TRUE(two.removed_effects.empty());
  ASSERT_FALSE(two.rounds[1].backward.empty());
  EXPECT_FALSE(two.rounds[1].backward.front().removed);
}

TEST(Diagnosis, RefusesTooFewObservationsAndBadNoise) {
  Observations few;
  few.values = Eigen::VectorXd::Zero(2);
  few.sigma = Eigen::VectorXd::Ones(2);
  few.group = {0, 1};
  EXPECT_THROW(diagnose(forward, few, candidates()), pipeline::InputError);
  auto bad = observe({}, 0.05, 1);
  bad.sigma[3] = 0.0;
  EXPECT_THROW(diagnose(forward, bad, candidates()), pipeline::InputError);
}

namespace {
// Two channels on x in [0, 4]: "markers" (baseline y = x) and "force" (baseline y = 2 x).
// Candidates: `stiffness` adds k x to the force and moves the markers by 0.5 k sin x (a stiffness
// knob also changes the displacement pattern); `softening` (null at its lower bound 0) takes
// s x^2 / 4 off the force; `marker_shift` moves the markers only. The outside-the-library law
// adds a stiffening b x^2 / 4 to the force and leaves the markers alone: only stiffness can take
// up part of it, at the price of the markers.
Eigen::VectorXd two_channel_forward(const EffectValues& values, double stiffening) {
  Eigen::VectorXd y(2 * kPoints);
  const double k = at(values, "stiffness", 0, 0.0), s = at(values, "softening", 0, 0.0);
  const double m = at(values, "marker_shift", 0, 0.0);
  for (int i = 0; i < kPoints; ++i) {
    const double x = 4.0 * i / (kPoints - 1);
    y[i] = x + 0.5 * k * std::sin(x) + m * std::cos(3.0 * x);
    y[kPoints + i] = 2.0 * x + k * x + (stiffening - s) * x * x / 4.0;
  }
  return y;
}

std::vector<EffectSpec> two_channel_candidates() {
  return {{"stiffness", "force and marker pattern", {{"k", 0.0, -1.0, 1.0, 1e-3, ""}}},
          {"softening", "force only, one-sided", {{"s", 0.0, 0.0, 1.0, 1e-3, ""}}},
          {"marker_shift", "markers only", {{"m", 0.0, -1.0, 1.0, 1e-3, ""}}}};
}

Observations two_channel_observations(const Eigen::VectorXd& truth, double sigma, unsigned seed) {
  std::mt19937 random(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  Observations o;
  o.values = truth;
  for (Eigen::Index i = 0; i < o.values.size(); ++i) o.values[i] += noise(random);
  o.sigma = Eigen::VectorXd::Constant(o.values.size(), sigma);
  for (int i = 0; i < kPoints; ++i) {
    o.group.push_back(i % 8);  // eight "markers"
    o.channel.emplace_back("markers");
  }
  for (int i = 0; i < kPoints; ++i) {
    o.group.push_back(-1 - i / 8);  // five force blocks
    o.channel.emplace_back("force");
  }
  return o;
}

const FitResult* fit_of(const DiagnosisRound& round, const std::string& effect) {
  for (const auto& f : round.fits)
    if (f.effect == effect) return &f;
  return nullptr;
}
}  // namespace

TEST(Diagnosis, ACorrectionThatExplainsTheForceButWorsensTheMarkersIsNotAdded) {
  const auto forward = [](const EffectValues& v) { return two_channel_forward(v, 0.0); };
  for (unsigned seed = 1; seed <= 3; ++seed) {
    const Observations o = two_channel_observations(two_channel_forward({}, 0.3), 0.05, seed);
    const auto result = diagnose(forward, o, two_channel_candidates());
    ASSERT_FALSE(result.rounds.empty());
    const DiagnosisRound& round = result.rounds.front();
    const FitResult* stiffness = fit_of(round, "stiffness");
    ASSERT_NE(stiffness, nullptr) << round.decision;
    // It explains much of the force chi-square...
    EXPECT_LT(stiffness->drop_p_value, 1e-6);
    EXPECT_LT(stiffness->held_out_channel_rms.at("force"), round.held_out_channel_rms.at("force"));
    // ...but predicts the markers worse, so it is reported and not added.
    EXPECT_GT(stiffness->held_out_channel_rms.at("markers"), round.held_out_channel_rms.at("markers"));
    EXPECT_EQ(stiffness->rejected, "explains the force but not the markers");
    // The one-sided softening would need s < 0: no fit slot.
    const auto softening = std::find_if(round.screening.begin(), round.screening.end(),
                                        [](const auto& s) { return s.effect == "softening"; });
    ASSERT_NE(softening, round.screening.end());
    EXPECT_FALSE(softening->infeasible.empty());
    EXPECT_GT(softening->score_statistic, 100.0);  // the unrestricted score would have ranked it first
    EXPECT_EQ(fit_of(round, "softening"), nullptr);
    EXPECT_TRUE(result.added_effects.empty()) << result.conclusion;
    EXPECT_TRUE(result.unexplained);
    EXPECT_NE(result.conclusion.find("not explained by the library"), std::string::npos) << result.conclusion;
    for (const auto& [channel, rms] : result.channel_rms_before)
      EXPECT_LE(result.channel_rms_after.at(channel), rms * (1.0 + 1e-12)) << channel;
  }
}

TEST(Diagnosis, AnEffectThatImprovesBothChannelsIsStillAdded) {
  const auto forward = [](const EffectValues& v) { return two_channel_forward(v, 0.0); };
  for (unsigned seed = 1; seed <= 3; ++seed) {
    const Observations o = two_channel_observations(two_channel_forward({{"stiffness", {0.3}}}, 0.0), 0.05, seed);
    const auto result = diagnose(forward, o, two_channel_candidates());
    ASSERT_EQ(result.added_effects, std::vector<std::string>{"stiffness"}) << result.conclusion;
    EXPECT_NEAR(result.final_values.at("stiffness")[0], 0.3, 0.02);
    EXPECT_FALSE(result.unexplained);
  }
}

TEST(Diagnosis, HeldOutOnTheMeasurementsAloneAPriorRowTheEffectMovesDoesNotRefuseIt) {
  // 40 marker rows and one prior row (value 0, sigma 1, like a modal floor's mode amplitude) that a
  // real stiffness moves by 20 k. The fit of k = 0.3 predicts every left-out marker better, but the
  // prior row, predicted from the markers alone, is 6 prior sd off: held out as a group of its own
  // (all rows, the default) it refuses the correction; with HeldOutRows::measurements it is always
  // fitted and only the markers judge.
  constexpr double kPriorGain = 20.0;
  const auto forward = [&](const EffectValues& v) {
    Eigen::VectorXd y(kPoints + 1);
    y.head(kPoints) = two_channel_forward(v, 0.0).head(kPoints);
    y[kPoints] = kPriorGain * at(v, "stiffness", 0, 0.0);
    return y;
  };
  const std::vector<EffectSpec> candidates = {two_channel_candidates().front()};
  for (unsigned seed = 1; seed <= 3; ++seed) {
    Observations o;
    o.values = forward({{"stiffness", {0.3}}});
    o.values[kPoints] = 0.0;  // the prior: amplitude 0
    std::mt19937 random(seed);
    std::normal_distribution<double> noise(0.0, 0.05);
    for (int i = 0; i < kPoints; ++i) o.values[i] += noise(random);
    o.sigma = Eigen::VectorXd::Constant(kPoints + 1, 0.05);
    o.sigma[kPoints] = 1.0;
    for (int i = 0; i < kPoints; ++i) {
      o.group.push_back(i % 8);
      o.channel.emplace_back("markers");
      o.prior.push_back(false);
    }
    o.group.push_back(-1);
    o.channel.emplace_back("modes");
    o.prior.push_back(true);
    DiagnosisOptions options;
    options.detection_powers.clear();
    const auto all_rows = diagnose(forward, o, candidates, options);
    ASSERT_FALSE(all_rows.rounds.empty());
    const FitResult* judged_by_all = fit_of(all_rows.rounds.front(), "stiffness");
    ASSERT_NE(judged_by_all, nullptr);
    EXPECT_LT(judged_by_all->held_out_channel_rms.at("markers"), all_rows.rounds.front().held_out_channel_rms.at("markers"));
    EXPECT_GT(judged_by_all->held_out_channel_rms.at("modes"), 4.0);
    EXPECT_EQ(judged_by_all->rejected, "explains the markers but not the modes");
    EXPECT_TRUE(all_rows.added_effects.empty());

    options.held_out_rows = HeldOutRows::measurements;
    const auto measured_rows = diagnose(forward, o, candidates, options);
    ASSERT_EQ(measured_rows.added_effects, std::vector<std::string>{"stiffness"}) << measured_rows.conclusion;
    const FitResult* judged_by_markers = fit_of(measured_rows.rounds.front(), "stiffness");
    ASSERT_NE(judged_by_markers, nullptr);
    EXPECT_EQ(judged_by_markers->held_out_channel_rms.count("modes"), 0u);
    // The fit itself is the same, only the judging differs: the prior row still pulls k towards 0,
    // to the closed-form minimum of sum((d_i - k s_i)^2) / sigma^2 + (20 k)^2 (markers s_i = sin(x_i) / 2).
    double sd = 0.0, ss = 0.0;
    for (int i = 0; i < kPoints; ++i) {
      const double sensitivity = 0.5 * std::sin(4.0 * i / (kPoints - 1));
      sd += sensitivity * (o.values[i] - 4.0 * i / (kPoints - 1)) / (0.05 * 0.05);
      ss += sensitivity * sensitivity / (0.05 * 0.05);
    }
    const double ridge = sd / (ss + kPriorGain * kPriorGain);
    EXPECT_NEAR(judged_by_markers->effect_values[0], judged_by_all->effect_values[0], 1e-9);
    EXPECT_NEAR(judged_by_markers->effect_values[0], ridge, 1e-4);
    EXPECT_LT(ridge, 0.28);
  }
}

TEST(Diagnosis, AnEffectWithinItsOwnUncertaintyOfTheNullIsNotAdded) {
  // Model error far above the noise (a stiffening 2.0 outside the library) widens the standard
  // errors by sqrt(chi-square / dof): a marker shift whose chi-square drop is "significant"
  // against the instrument noise alone is within its own uncertainty of zero.
  const auto forward = [](const EffectValues& v) { return two_channel_forward(v, 0.0); };
  Eigen::VectorXd truth = two_channel_forward({{"marker_shift", {0.03}}}, 2.0);
  const Observations o = two_channel_observations(truth, 0.02, 5);
  std::vector<EffectSpec> candidates = two_channel_candidates();
  candidates.erase(candidates.begin());  // no stiffness knob
  const auto result = diagnose(forward, o, candidates);
  ASSERT_FALSE(result.rounds.empty());
  const FitResult* shift = fit_of(result.rounds.front(), "marker_shift");
  ASSERT_NE(shift, nullptr) << result.rounds.front().decision;
  EXPECT_LT(shift->drop_p_value, 0.01 / 2);                 // significant against the noise alone
  ASSERT_EQ(shift->standard_errors.size(), 1u);
  EXPECT_LT(std::abs(shift->effect_values[0]), 3.5 * shift->standard_errors[0]);
  EXPECT_NE(shift->rejected.find("within its own uncertainty"), std::string::npos) << shift->rejected;
  EXPECT_TRUE(result.added_effects.empty());
  EXPECT_TRUE(result.unexplained);
}

TEST(Diagnosis, AnUnconvergedFitIsRestartedOrReportedWithoutStandardErrors) {
  DiagnosisOptions one_start;
  one_start.max_iterations = 1;
  one_start.fit_starts = 1;
  const Observations o = observe({{"saturation", {0.8, 2.0}}}, 0.02, 7);
  const auto unconverged = diagnose(forward, o, candidates(), one_start);
  ASSERT_FALSE(unconverged.rounds.empty());
  const FitResult* saturation = fit_of(unconverged.rounds.front(), "saturation");
  ASSERT_NE(saturation, nullptr);
  EXPECT_FALSE(saturation->converged);
  EXPECT_TRUE(saturation->standard_errors.empty());
  EXPECT_NE(saturation->rejected.find("did not converge"), std::string::npos);
  for (const auto& name : unconverged.added_effects) {
    const FitResult* f = nullptr;
    for (const auto& round : unconverged.rounds)
      if (round.winner == name) f = fit_of(round, name);
    ASSERT_NE(f, nullptr);
    EXPECT_TRUE(f->converged) << name << " added unconverged";
  }

  DiagnosisOptions restarts = one_start;
  restarts.max_iterations = 8;
  restarts.fit_starts = 3;
  const auto restarted = diagnose(forward, o, candidates(), restarts);
  ASSERT_FALSE(restarted.added_effects.empty()) << restarted.conclusion;
  EXPECT_EQ(restarted.added_effects.front(), "saturation");
  const FitResult* refit = fit_of(restarted.rounds.front(), "saturation");
  ASSERT_NE(refit, nullptr);
  EXPECT_TRUE(refit->converged);
  EXPECT_EQ(refit->standard_errors.size(), 2u);
  EXPECT_NEAR(restarted.final_values.at("saturation")[0], 0.8, 0.16);
}

TEST(Diagnosis, AFitPinnedAtABoundReachesTheConstrainedOptimumInFewRuns) {
  // The hidden relaxation time (2.0) lies beyond the range offered (tau <= 1.5): the fit must end
  // with tau on its bound and the amplitude at its least-squares value for that tau (linear in
  // the amplitude, so known in closed form), without creeping along the bound.
  const Observations observations = observe({{"saturation", {0.8, 2.0}}}, 0.02, 7);
  std::vector<EffectSpec> pinned = {
      {"saturation", "relaxing step", {{"amplitude", 0.0, -3.0, 3.0, 1e-3, ""}, {"tau", 1.0, 0.1, 1.5, 1e-3, ""}}}};
  DiagnosisOptions options;
  options.max_rounds = 1;
  const auto result = diagnose(forward, observations, pinned, options);
  ASSERT_EQ(result.rounds.size(), 1u);
  ASSERT_FALSE(result.rounds[0].fits.empty());
  const FitResult& fit = result.rounds[0].fits[0];
  ASSERT_TRUE(fit.converged) << fit.rejected;
  double shape_sum = 0.0, projection = 0.0;
  for (int i = 0; i < kPoints; ++i) {
    const double x = 4.0 * i / (kPoints - 1);
    const double shape = 1.0 - std::exp(-x / 1.5);
    shape_sum += shape * shape;
    projection += shape * (observations.values[i] - x);
  }
  EXPECT_EQ(fit.effect_values[1], 1.5);
  EXPECT_NEAR(fit.effect_values[0], projection / shape_sum, 1e-4);
  EXPECT_LE(fit.forward_evaluations, 20) << "iterations " << fit.iterations << ", starts " << fit.starts;
}
