#pragma once
// The statistics of the discrepancy workflow, independent of any particular simulation:
// a forward model maps the values of switched-on effects to predicted observations; the diagnosis
// asks whether the residual exceeds the noise (chi-square), screens candidate effects by a score
// (Lagrange-multiplier) test on finite-difference sensitivities projected against what is already
// fitted, fits the best ones (bounded Levenberg-Marquardt), compares them by held-out prediction and
// information criteria, and adds the winner, round after round, until nothing significant is left.
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/diagnosis/detection_limit.hpp"

namespace prostasim::diagnosis {

struct EffectParameter {
  std::string name;         // unit-named: "boundary_stiffness_kpa_per_mm"
  double null_value = 0.0;  // the value at which the effect is absent
  double lower = 0.0;       // documented range
  double upper = 1.0;
  double step = 1e-3;       // finite-difference step and natural scale of the parameter
  std::string help;
  // A typical magnitude (NaN: none): the detectability report says whether an effect of this
  // size would be noticed in the data at hand.
  double typical = std::numeric_limits<double>::quiet_NaN();
};

struct EffectSpec {
  std::string name;  // "boundary_penalty", "organ_stiffness_bias:prostate", ...
  std::string description;
  std::vector<EffectParameter> parameters;
};

// Effect name -> its parameter values (in the order of EffectSpec::parameters).
using EffectValues = std::map<std::string, std::vector<double>>;

// Predicted observations for the given effects; effects not in the map are at their null value.
using ForwardModel = std::function<Eigen::VectorXd(const EffectValues&)>;

struct Observations {
  Eigen::VectorXd values;           // measured
  Eigen::VectorXd sigma;            // noise standard deviation of each observation (> 0)
  std::vector<int> group;           // held-out group: marker id, or depth order for insertion
  std::vector<std::string> labels;  // "marker 3 dy_mm", "tip x_mm at 20 mm"
  // The measuring instrument of each row ("markers", "force", "tip"); empty: one channel. A
  // correction must predict every channel it changes better, not only the total chi-square.
  std::vector<std::string> channel;
  // The share of a degree of freedom each row gives to nuisance amplitudes the forward model fits
  // inside itself (the modal model floor's modes: a data row its leverage h_i, a mode's prior row
  // 1 - its expected a*^2; they sum to the modes' count); empty: none. The chi-square over all
  // rows then has sum(1 - share) degrees of freedom, the data rows' count.
  Eigen::VectorXd fitted_share;
  // Rows that carry a prior, not a measurement (the modal floor's mode rows: value 0, sigma 1);
  // empty: none. With HeldOutRows::measurements they are always fitted and never predicted.
  std::vector<bool> prior;
};

// Degrees of freedom of the chi-square over every row less `fitted` parameters: the rows' count
// less their fitted shares and `fitted` (at least 1).
double degrees_of_freedom(const Observations& observations, int fitted);

enum class HeldOutScheme {
  leave_one_group_out,   // markers: leave one marker out
  fit_prefix_predict_rest  // insertion: fit the first part of the depths, predict the rest
};

// Which rows the held-out prediction predicts. A prior row (the modal floor's mode amplitude) is
// no measurement: predicting it from the data asks how far the data push the nuisance amplitudes,
// which a correction that hands part of the signal to the modes is blamed for even when it
// predicts every left-out marker and the force better.
enum class HeldOutRows {
  all,          // every group, the prior rows' as one (as before)
  measurements  // only the measured rows; the prior rows are always fitted
};

struct DiagnosisOptions {
  double significance = 0.01;   // family-wise level of the residual and screening tests
  int max_rounds = 3;
  int fits_per_round = 3;       // how many screened candidates are fitted
  int max_iterations = 25;      // Levenberg-Marquardt
  // Update the Jacobian by Broyden rank-one steps between finite-difference evaluations (one
  // forward run per iteration instead of 1 + parameters); a fresh finite-difference Jacobian is
  // taken when a step fails and at the end (standard errors, held-out prediction).
  bool broyden = true;
  HeldOutScheme held_out = HeldOutScheme::leave_one_group_out;
  double prefix_fraction = 0.6;  // fit_prefix_predict_rest: share of groups used to fit
  HeldOutRows held_out_rows = HeldOutRows::all;
  // A channel is judged when the correction moves its prediction by at least this noncentrality
  // (sum over its rows of (change / sigma)^2): a correct effect then lowers the channel's held-out
  // sum of squares by lambda +- 2 sqrt(lambda), so requiring a decrease rejects it with probability
  // Phi(-sqrt(lambda) / 2) <= 2.3%. Channels moved less cannot tell and are not judged.
  double judged_channel_noncentrality = 16.0;
  // Starts of a fit that ends unconverged: the first from the current model (secant Jacobians),
  // then from its end point and from the candidate's typical value (finite-difference Jacobians).
  int fit_starts = 3;
  // When no single candidate qualifies although some explain part of the residual, every pair of
  // feasible candidates is screened jointly and this many of the best-screening pairs are fitted.
  int pair_fits = 3;
  // Forward runs evaluated at the same time (the screening's columns, a Jacobian's columns, the
  // fits of a round). Above 1 the forward model is called from several threads and must allow it.
  // The result does not depend on it: every run is a function of its effect values alone and the
  // results are collected in a fixed order, so any thread count gives the same bytes.
  int threads = 1;
  // "Anything left?" also tested per channel (Bonferroni over the channels): for sigmas that are
  // mostly model floor in one channel (model_floor.hpp), whose many rows would dilute another's
  // significant residual in the whole chi-square. Off: the whole chi-square alone, as before.
  bool per_channel_test = false;
  // "Anything left?" also asked of the candidates: when the whole chi-square (and the per-channel
  // tests) finds the residual at the noise, the round still screens, and goes on when a
  // candidate's feasible score is significant; the residual test is then held at significance / 2
  // and the candidates' smallest p at the other half (Bonferroni over the two questions), each
  // candidate's p against the level that spends that half exactly on the candidates' correlated
  // signatures (screening_level.hpp; at least significance / (2 candidates)). For error models whose
  // sigmas are mostly model floor, or whose floor takes most of an effect's signature into its
  // modes (model_floor.hpp): an effect's signature of a few dozen chi-square units spread over a
  // thousand rows passes no omnibus test, but a one-parameter score test sees it. Off: the
  // residual test alone decides, as before.
  bool screen_past_noise = false;
  // After a round adds an effect, every effect added in an earlier round is refitted out (the
  // others free) and removed when the data do not need it: its removal raises the chi-square
  // by less than the screening's level allows (p >= significance / candidates), or the model
  // without it already has its residual at the noise (the test that stops the rounds). A first
  // round's best single effect can be a stand-in for two real ones that are found later (it then
  // ends near its null value, still significant in the joint fit); forward selection alone keeps
  // it. A removed effect is not screened again. Off: forward selection alone, as before.
  bool backward_step = true;
  // Powers at which the diagnosis reports each candidate's detection limit against the model as
  // given (detection_limit.hpp): the smallest change of each parameter the deciding test would see.
  // It costs a forward run per parameter whose null is a bound of its range (the secant to its
  // typical value) on the uncorrected model,
  // and one per parameter when the first round did not screen (the residual at the noise from the
  // start). Empty: no limits and no extra runs.
  std::vector<double> detection_powers = {0.5, 0.9};
  std::function<void(const std::string&)> progress;  // optional progress lines
};

struct ScreeningResult {
  std::string effect;
  double score_statistic = 0.0;     // LM statistic, chi-square with k dof under "no effect"
  double p_value = 1.0;
  double explained_fraction = 0.0;  // share of the residual chi-square the sensitivity can explain
  // Linearised signal of the effect at its typical magnitude (projected against what is
  // fitted): noncentrality sum((J dtheta)^2) and the power of this round's screening test.
  double typical_noncentrality = std::numeric_limits<double>::quiet_NaN();
  double typical_detection_probability = std::numeric_limits<double>::quiet_NaN();
  std::string unavailable;  // non-empty when the forward model failed for this candidate
  // The score restricted to the directions the range allows at the null value (a parameter whose
  // null is a bound can only move inward); candidates are ranked by it. Zero with `infeasible`
  // set: the residual asks for the effect with the wrong sign (e.g. a negative relaxed fraction),
  // so fitting it can only end at its null value and it gets no fit slot.
  double feasible_score = 0.0;
  std::string infeasible;
};

struct FitResult {
  std::string effect;                   // the new effect, or "a + b" for two fitted together
  std::vector<std::string> effects;     // the new effects (one, or two when fitted together)
  EffectValues values;                  // all active effects, the new ones included
  std::vector<double> effect_values;    // the new effects' fitted parameters, in `effects` order
  // From the Gauss-Newton covariance scaled by max(1, chi-square / dof) (model error widens
  // them); empty when the fit did not converge.
  std::vector<double> standard_errors;
  double chi_square = 0.0;
  double chi_square_drop = 0.0;         // likelihood-ratio statistic against the round's start
  double drop_p_value = 1.0;
  double aic = 0.0;
  double bic = 0.0;
  double held_out_rms = 0.0;            // held-out prediction error in units of sigma
  int iterations = 0;
  int forward_evaluations = 0;         // of this fit, its restarts included (cached elastic runs count too)
  bool converged = false;
  int starts = 1;                       // fits run (restarts after an unconverged one)
  // An effect within its own uncertainty of its null value is never added. One new effect: judged
  // by the chi-square drop over max(1, reduced chi-square of the fit) (a likelihood ratio against
  // the model with it at its null, widened by model error as the standard errors are). Two fitted
  // together: each by the Wald statistic of its parameters against their null values (covariance
  // as for the standard errors), recorded for one effect too.
  double null_distance_statistic = 0.0;
  double null_distance_p_value = 1.0;
  double wald_statistic = 0.0;
  double wald_p_value = 1.0;
  // Per channel: held-out RMS (sigma units) of this fit, and the noncentrality of the change of
  // the prediction against the round's model (whether the channel is judged).
  std::map<std::string, double> held_out_channel_rms;
  std::map<std::string, double> channel_change_noncentrality;
  std::vector<std::string> worse_channels;  // judged channels whose held-out prediction got worse
  std::string rejected;                     // why the fit cannot be added (empty: eligible)
  // The new effect's fitted value sits on the edge of its documented range: the effect could not
  // explain the data inside its range. Such a fit wins only when no fit inside its range qualifies.
  bool at_range_edge = false;
};

// The backward step's refit of the model without one effect added in an earlier round.
struct BackwardStep {
  std::string effect;               // the effect refitted out
  EffectValues values;              // the refit's values (the effect absent)
  bool converged = false;
  double chi_square_without = 0.0;  // of the refit
  double chi_square_increase = 0.0;  // over the model with it (likelihood-ratio statistic)
  double increase_p_value = 0.0;     // chi-square with the effect's parameter count
  double p_value_without = 0.0;      // the residual test of the model without it
  bool removed = false;
  std::string decision;              // one sentence: kept or removed, and why
};

struct DiagnosisRound {
  double chi_square = 0.0;  // at the start of the round
  int degrees_of_freedom = 0;
  double p_value = 1.0;     // is anything left to explain?
  std::vector<ScreeningResult> screening;  // sorted, best first
  // When no single fit qualified: every pair of feasible candidates screened jointly, best first.
  std::vector<ScreeningResult> pair_screening;
  std::vector<FitResult> fits;             // sorted by held-out error, best first
  std::string winner;                      // empty when nothing was added
  std::vector<std::string> indistinguishable;  // candidates the data cannot tell from the winner
  std::string decision;                    // one sentence: what was decided and why
  // With screen_past_noise: the level each candidate's score p was held to (the family-wise
  // level spent on this round's candidates, screening_level.hpp) and Bonferroni's bound on it.
  double screening_level = std::numeric_limits<double>::quiet_NaN();
  double screening_level_bonferroni = std::numeric_limits<double>::quiet_NaN();
  std::map<std::string, double> held_out_channel_rms;  // of the round's model, per channel
  // After the winner was added: each earlier effect refitted out, in the order tested (an effect
  // removed makes the others be tested again).
  std::vector<BackwardStep> backward;
};

struct DiagnosisResult {
  std::vector<DiagnosisRound> rounds;
  EffectValues final_values;
  std::vector<std::string> added_effects;  // in the order they were added, the removed ones left out
  std::vector<std::string> removed_effects;  // added, then removed by a backward step
  double final_chi_square = 0.0;
  double final_p_value = 1.0;
  int forward_evaluations = 0;
  // In-sample RMS of the weighted residual (sigma units) per channel, before and after.
  std::map<std::string, double> channel_rms_before, channel_rms_after;
  // The residual is still above the noise when the diagnosis stops: nothing in the candidate
  // library (within max_rounds effects) explains it; the conclusion says so.
  bool unexplained = false;
  std::string conclusion;
  // Candidate -> its detection limits against the model as given (no effect added): how large an
  // effect these data could hide, for the test that decides whether it is seen (with
  // screen_past_noise its own score test at the first round's screening level, otherwise the residual
  // test, which has to fire before any candidate is fitted). Empty without detection_powers.
  std::map<std::string, std::vector<DetectionLimit>> detection_limits;
  std::string detection_test;  // which test, in words
};

// Throws InputError when the observations are inconsistent (sizes, sigma <= 0) or too few to fit.
DiagnosisResult diagnose(const ForwardModel& model, const Observations& observations,
                         const std::vector<EffectSpec>& candidates,
                         const DiagnosisOptions& options = {});

// Is anything left to explain in a residual weighted by its sigma (`fitted` parameters)? The
// chi-square of the whole against the noise, and with `per_channel` also each channel's own
// (Bonferroni over the channels, the smallest p wins): when one channel carries far more rows
// than information (markers whose sigma is mostly model floor), its chi-square would otherwise
// dilute a significant residual in another (the force).
double residual_p_value(const Eigen::VectorXd& weighted_residual, const Observations& observations, int fitted,
                        bool per_channel);

// chi-square upper tail probability P(X > x), X ~ chi2(dof).
double chi_square_upper_tail(double x, double dof);
// x with P(X > x) = alpha, X ~ chi2(dof).
double chi_square_upper_quantile(double alpha, int dof);
// Power of a chi-square test at level alpha with dof degrees of freedom against an effect whose
// noncentrality (sum of squared signature / sigma) is given: P(chi2(dof, lambda) > critical).
double detection_probability(double noncentrality, int dof, double alpha);

nlohmann::json to_json(const DiagnosisResult& result);

}  // namespace prostasim::diagnosis
