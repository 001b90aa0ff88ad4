#include "prostasim/diagnosis/screening_level.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <random>
#include <stdexcept>

#include <Eigen/Dense>

#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/diagnosis/effect_library.hpp"

namespace prostasim::diagnosis {

namespace {

Eigen::MatrixXd pseudo_inverse_symmetric(const Eigen::MatrixXd& normal) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(normal);
  const Eigen::VectorXd values = eigen.eigenvalues();
  const double cutoff = 1e-12 * std::max(values.maxCoeff(), 1e-300);
  Eigen::VectorXd inverse = values.unaryExpr([&](double v) { return v > cutoff ? 1.0 / v : 0.0; });
  return eigen.eigenvectors() * inverse.asDiagonal() * eigen.eigenvectors().transpose();
}

// The restricted score from the normal equations (gram = S^T S, gradient = S^T r): the same
// active set as feasible_score. `inverse_of` gives the pseudo-inverse of the free parameters'
// block of gram for a mask of free parameters (bit k: parameter k free).
template <typename InverseOf>
double feasible_score_normal(const Eigen::MatrixXd& gram, const Eigen::VectorXd& gradient, const EffectSpec& spec,
                             InverseOf&& inverse_of, std::vector<std::string>& held) {
  const std::size_t count = spec.parameters.size();
  std::vector<bool> free(count, true);
  for (std::size_t pass = 0; pass <= count; ++pass) {
    std::vector<Eigen::Index> columns;
    for (std::size_t k = 0; k < count; ++k)
      if (free[k]) columns.push_back(static_cast<Eigen::Index>(k));
    if (columns.empty()) return 0.0;
    Eigen::VectorXd g(static_cast<Eigen::Index>(columns.size()));
    for (std::size_t c = 0; c < columns.size(); ++c) g[static_cast<Eigen::Index>(c)] = gradient[columns[c]];
    const Eigen::VectorXd step = inverse_of(gram, columns) * g;
    bool changed = false;
    for (std::size_t c = 0; c < columns.size(); ++c) {
      const EffectParameter& p = spec.parameters[static_cast<std::size_t>(columns[c])];
      const double d = step[static_cast<Eigen::Index>(c)];
      if ((p.null_value <= p.lower && d < 0.0) || (p.null_value >= p.upper && d > 0.0)) {
        free[static_cast<std::size_t>(columns[c])] = false;
        held.push_back(p.name);
        changed = true;
      }
    }
    if (!changed) return g.dot(step);
  }
  return 0.0;
}

Eigen::MatrixXd block_inverse(const Eigen::MatrixXd& gram, const std::vector<Eigen::Index>& columns) {
  const auto n = static_cast<Eigen::Index>(columns.size());
  Eigen::MatrixXd block(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) block(i, j) = gram(columns[static_cast<std::size_t>(i)], columns[static_cast<std::size_t>(j)]);
  return pseudo_inverse_symmetric(block);
}

// One candidate's normal matrix and its blocks' inverses, made once per mask of free parameters:
// a draw then costs a product of a few numbers.
struct CandidateNormal {
  Eigen::MatrixXd gram;  // S^T S
  std::map<unsigned long, Eigen::MatrixXd> inverses;

  const Eigen::MatrixXd& inverse(const Eigen::MatrixXd& g, const std::vector<Eigen::Index>& columns) {
    unsigned long mask = 0;
    for (const Eigen::Index c : columns) mask |= 1UL << static_cast<unsigned>(c);
    auto it = inverses.find(mask);
    if (it == inverses.end()) it = inverses.emplace(mask, block_inverse(g, columns)).first;
    return it->second;
  }
};

}  // namespace

Eigen::MatrixXd pseudo_inverse_normal(const Eigen::MatrixXd& j) { return pseudo_inverse_symmetric(j.transpose() * j); }

double feasible_score(const Eigen::MatrixXd& sensitivity, const Eigen::VectorXd& residual, const EffectSpec& spec,
                      std::vector<std::string>& held) {
  const Eigen::MatrixXd gram = sensitivity.transpose() * sensitivity;
  return feasible_score_normal(gram, sensitivity.transpose() * residual, spec, block_inverse, held);
}

ScreeningLevel family_wise_screening_level(const std::vector<Eigen::MatrixXd>& sensitivities,
                                           const std::vector<const EffectSpec*>& candidates, double alpha_family,
                                           const ScreeningLevelOptions& options) {
  if (sensitivities.size() != candidates.size())
    throw std::invalid_argument("family_wise_screening_level: one sensitivity per candidate");
  if (!(alpha_family > 0.0 && alpha_family < 1.0) || options.draws < 1)
    throw std::invalid_argument("family_wise_screening_level: alpha in (0, 1) and at least one draw");
  ScreeningLevel level;
  level.bonferroni_alpha = alpha_family / static_cast<double>(std::max<std::size_t>(1, candidates.size()));
  level.per_candidate_alpha = level.bonferroni_alpha;
  if (candidates.empty()) return level;

  // The scores see the residual r only through g = S^T r, over all candidates' columns S at once,
  // and with r standard normal g is normal with covariance G = S^T S: a draw is G^(1/2) v with v
  // standard normal of the span's dimension, a few numbers instead of one per data row. The level
  // then depends on G alone.
  std::vector<Eigen::Index> first_column;
  Eigen::Index total_columns = 0;
  for (std::size_t k = 0; k < sensitivities.size(); ++k) {
    if (sensitivities[k].cols() != static_cast<Eigen::Index>(candidates[k]->parameters.size()))
      throw std::invalid_argument("family_wise_screening_level: one column per parameter of " + candidates[k]->name);
    if (candidates[k]->parameters.size() > 8 * sizeof(unsigned long))
      throw std::invalid_argument("family_wise_screening_level: too many parameters in " + candidates[k]->name);
    first_column.push_back(total_columns);
    total_columns += sensitivities[k].cols();
  }
  const Eigen::Index rows = sensitivities.front().rows();
  Eigen::MatrixXd stacked(rows, total_columns);
  for (std::size_t k = 0; k < sensitivities.size(); ++k) {
    if (sensitivities[k].rows() != rows)
      throw std::invalid_argument("family_wise_screening_level: sensitivities of unequal rows");
    stacked.middleCols(first_column[k], sensitivities[k].cols()) = sensitivities[k];
  }
  const Eigen::MatrixXd gram = stacked.transpose() * stacked;
  // The level is a function of G, the candidates' bounds, alpha and the draws: a process that
  // screens the same signatures again (a benchmark's repeated diagnoses of one model) reads it back.
  std::string key(reinterpret_cast<const char*>(gram.data()), sizeof(double) * static_cast<std::size_t>(gram.size()));
  for (const EffectSpec* spec : candidates) {
    key += static_cast<char>(spec->parameters.size());
    for (const auto& p : spec->parameters) key += static_cast<char>((p.null_value <= p.lower) + 2 * (p.null_value >= p.upper));
  }
  key.append(reinterpret_cast<const char*>(&alpha_family), sizeof alpha_family);
  key.append(reinterpret_cast<const char*>(&options.draws), sizeof options.draws);
  key.append(reinterpret_cast<const char*>(&options.seed), sizeof options.seed);
  static std::mutex memo_mutex;
  static std::map<std::string, ScreeningLevel> memo;
  {
    const std::lock_guard<std::mutex> lock(memo_mutex);
    if (const auto it = memo.find(key); it != memo.end()) return it->second;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(gram);
  const double cutoff = 1e-12 * std::max(eigen.eigenvalues().maxCoeff(), 1e-300);
  std::vector<Eigen::Index> kept;
  for (Eigen::Index i = 0; i < gram.rows(); ++i)
    if (eigen.eigenvalues()[i] > cutoff) kept.push_back(i);
  const auto rank = static_cast<Eigen::Index>(kept.size());
  level.span_dimension = static_cast<int>(rank);
  level.draws = options.draws;
  if (rank == 0) return level;
  Eigen::MatrixXd root(total_columns, rank);  // root root^T = G
  for (Eigen::Index c = 0; c < rank; ++c)
    root.col(c) = eigen.eigenvectors().col(kept[static_cast<std::size_t>(c)]) *
                  std::sqrt(eigen.eigenvalues()[kept[static_cast<std::size_t>(c)]]);

  std::vector<CandidateNormal> reduced(sensitivities.size());
  for (std::size_t k = 0; k < sensitivities.size(); ++k) {
    const auto count = sensitivities[k].cols();
    reduced[k].gram = gram.block(first_column[k], first_column[k], count, count);
  }

  std::mt19937_64 random(options.seed);
  std::normal_distribution<double> unit(0.0, 1.0);
  std::vector<double> smallest_p(static_cast<std::size_t>(options.draws));
  Eigen::VectorXd v(rank), g(total_columns);
  std::vector<std::string> held;
  // Candidates with the same number of parameters compare by their scores; p is computed once
  // per count (the chi-square tail is the dear part of a draw).
  std::map<std::size_t, double> largest_score;
  for (auto& draw : smallest_p) {
    for (Eigen::Index i = 0; i < rank; ++i) v[i] = unit(random);
    g.noalias() = root * v;
    for (auto& entry : largest_score) entry.second = 0.0;
    for (std::size_t k = 0; k < candidates.size(); ++k) {
      CandidateNormal& candidate = reduced[k];
      const EffectSpec& spec = *candidates[k];
      double score = 0.0;
      if (spec.parameters.size() == 1) {  // most candidates: no allocation
        const double norm = candidate.gram(0, 0), gk = g[first_column[k]];
        const EffectParameter& p = spec.parameters.front();
        const bool outward = (p.null_value <= p.lower && gk < 0.0) || (p.null_value >= p.upper && gk > 0.0);
        score = norm > 0.0 && !outward ? gk * gk / norm : 0.0;
      } else {
        held.clear();
        score = feasible_score_normal(
            candidate.gram, g.segment(first_column[k], static_cast<Eigen::Index>(spec.parameters.size())), spec,
            [&](const Eigen::MatrixXd& block, const std::vector<Eigen::Index>& columns) -> const Eigen::MatrixXd& {
              return candidate.inverse(block, columns);
            },
            held);
      }
      double& largest = largest_score[spec.parameters.size()];
      largest = std::max(largest, score);
    }
    double p_min = 1.0;
    for (const auto& [count, score] : largest_score)
      p_min = std::min(p_min, chi_square_upper_tail(score, static_cast<double>(count)));
    draw = p_min;
  }
  // The largest level below which at most alpha of the draws' smallest p fall.
  const auto index = static_cast<std::size_t>(std::floor(alpha_family * static_cast<double>(options.draws)));
  std::nth_element(smallest_p.begin(), smallest_p.begin() + static_cast<std::ptrdiff_t>(index), smallest_p.end());
  level.per_candidate_alpha = std::max(level.bonferroni_alpha, smallest_p[index]);
  const std::lock_guard<std::mutex> lock(memo_mutex);
  if (memo.size() >= 256) memo.clear();  // bounded: a long-running process screens many models
  memo.emplace(key, level);
  return level;
}

}  // namespace prostasim::diagnosis
