#pragma once
// Each candidate's own score test, and the level at which the screening past the noise decides
// with it. The screening names the candidate with the smallest p of all; for that to falsely name
// something on data from the error model alone with probability alpha, each candidate's p is
// compared with a level below alpha. Bonferroni's alpha / K is a bound that holds whatever the
// candidates' correlation; when their signatures overlap (stiffness factors of neighbouring organs
// all scale the guide force) the smallest p of K correlated tests is less extreme than that of K
// independent ones, and the bound spends power the data had. The level here is the exact one for
// the candidates' signatures at hand: the alpha-quantile of the smallest p under the error model.
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace prostasim::diagnosis {

struct EffectSpec;

// The score of a candidate restricted to the directions its range allows at the null value
// (active set: a parameter whose null is a bound and whose unrestricted step leaves the range is
// held at the bound and the rest refitted). `sensitivity` holds one weighted column per parameter
// (projected against what is fitted), `residual` the weighted residual. Returns the restricted
// score; `held` receives the parameters held at their bound.
double feasible_score(const Eigen::MatrixXd& sensitivity, const Eigen::VectorXd& residual, const EffectSpec& spec,
                      std::vector<std::string>& held);

// (J^T J)^+ by the eigen-decomposition, eigenvalues below 1e-12 of the largest dropped.
Eigen::MatrixXd pseudo_inverse_normal(const Eigen::MatrixXd& j);

struct ScreeningLevelOptions {
  int draws = 100000;                 // of the whitened noise, in the candidates' span
  std::uint64_t seed = 20261224;      // fixed: the same signatures give the same level
};

struct ScreeningLevel {
  double per_candidate_alpha = 0.0;  // each candidate's p is compared with this
  double bonferroni_alpha = 0.0;     // alpha / K, the bound it never falls below
  int span_dimension = 0;            // of the candidates' signatures together
  int draws = 0;
};

// The per-candidate level at which the smallest feasible-score p of `candidates` (their weighted,
// projected sensitivities in `sensitivities`, in the same order) falls below it with probability
// `alpha_family` when the weighted residual is standard normal noise. Estimated from `draws`
// draws of that noise in the span of the signatures (the scores see nothing else), never below
// the Bonferroni level: that bound holds exactly, so a draw below it is the estimate's own scatter.
ScreeningLevel family_wise_screening_level(const std::vector<Eigen::MatrixXd>& sensitivities,
                                           const std::vector<const EffectSpec*>& candidates, double alpha_family,
                                           const ScreeningLevelOptions& options = {});

}  // namespace prostasim::diagnosis
