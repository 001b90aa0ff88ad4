#include "prostasim/contact/gauss_seidel.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <Eigen/LU>
#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::contact {

int ConstraintProblem::add_row(ConstraintKind kind, double free_value_mm, int normal, double mu) {
  const int row = rows();
  free_value.conservativeResize(row + 1);
  free_value[row] = free_value_mm;
  kinds.push_back(kind);
  normal_row.push_back(normal);
  friction_coefficient.push_back(mu);
  return row;
}

namespace {
void check_problem(const ConstraintProblem& problem) {
  const int n = problem.rows();
  PROSTASIM_CHECK(problem.compliance.rows() == n && problem.compliance.cols() == n &&
                      static_cast<int>(problem.kinds.size()) == n &&
                      static_cast<int>(problem.normal_row.size()) == n &&
                      static_cast<int>(problem.friction_coefficient.size()) == n,
                  InternalError, fmt::format("constraint problem of {} rows has inconsistent sizes", n));
  for (int i = 0; i < n; ++i) {
    if (problem.kinds[i] != ConstraintKind::friction) continue;
    const int normal = problem.normal_row[i];
    PROSTASIM_CHECK(normal >= 0 && normal < n && problem.kinds[normal] == ConstraintKind::unilateral,
                    InternalError, fmt::format("friction row {} has no unilateral normal row", i));
  }
}

// Friction rows grouped by their normal row, so a contact's tangents are projected together.
std::vector<std::vector<int>> friction_groups(const ConstraintProblem& problem) {
  std::vector<std::vector<int>> groups(static_cast<std::size_t>(problem.rows()));
  for (int i = 0; i < problem.rows(); ++i)
    if (problem.kinds[i] == ConstraintKind::friction) groups[problem.normal_row[i]].push_back(i);
  return groups;
}

// The bilateral rows as one directly solved block: W_bb factorised once, W's bilateral columns
// kept to update every row's value after a block step.
struct BilateralBlock {
  std::vector<int> rows;  // empty: point updates
  Eigen::PartialPivLU<Eigen::MatrixXd> lu;
  Eigen::MatrixXd columns;  // W(:, rows)
  double rcond = 0.0;
  std::string note;  // for the summary message
};

BilateralBlock make_bilateral_block(const ConstraintProblem& problem, const GaussSeidelOptions& options) {
  BilateralBlock block;
  if (!options.bilateral_block) return block;
  std::vector<int> rows;
  for (int i = 0; i < problem.rows(); ++i)
    if (problem.kinds[i] == ConstraintKind::bilateral) rows.push_back(i);
  // One bilateral row is its own point update: keep the point method's arithmetic.
  if (rows.size() < 2) return block;
  const int nb = static_cast<int>(rows.size());
  Eigen::MatrixXd w_bb(nb, nb);
  for (int a = 0; a < nb; ++a)
    for (int c = 0; c < nb; ++c) w_bb(a, c) = problem.compliance(rows[a], rows[c]);
  block.lu.compute(w_bb);
  block.rcond = block.lu.rcond();
  if (!(block.rcond >= options.block_min_rcond) || !block.lu.matrixLU().allFinite()) {
    block.note = fmt::format("bilateral block singular (rcond {:.1e}), point updates; ", block.rcond);
    return block;
  }
  block.columns.resize(problem.rows(), nb);
  for (int c = 0; c < nb; ++c) block.columns.col(c) = problem.compliance.col(rows[c]);
  block.rows = std::move(rows);
  block.note = fmt::format("block Gauss-Seidel ({} bilateral rows direct, rcond {:.1e}), ",
                           block.rows.size(), block.rcond);
  return block;
}
}  // namespace

double constraint_violation(const ConstraintProblem& problem, const Eigen::VectorXd& lambda) {
  const Eigen::VectorXd g = problem.free_value + problem.compliance * lambda;
  double worst = 0.0;
  for (int i = 0; i < problem.rows(); ++i) {
    double violation = 0.0;
    switch (problem.kinds[i]) {
      case ConstraintKind::bilateral:
        violation = std::abs(g[i]);
        break;
      case ConstraintKind::unilateral:
        // Complementarity: penetration, pulling, or a separated contact that still pushes.
        violation = std::max({-g[i], 0.0, lambda[i] > 0 ? std::abs(g[i]) : 0.0});
        if (lambda[i] < 0) violation = std::max(violation, 1.0);
        break;
      case ConstraintKind::friction: {
        const double limit = problem.friction_coefficient[i] * lambda[problem.normal_row[i]];
        // Sticking rows must not slip; rows at the friction limit may.
        violation = std::abs(lambda[i]) < limit * (1.0 - 1e-9) ? std::abs(g[i]) : 0.0;
        break;
      }
    }
    worst = std::max(worst, violation);
  }
  return worst;
}

GaussSeidelSummary solve_projected_gauss_seidel(const ConstraintProblem& problem,
                                                Eigen::VectorXd& lambda,
                                                const GaussSeidelOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  check_problem(problem);
  const int n = problem.rows();
  GaussSeidelSummary summary;
  if (lambda.size() != n) lambda = Eigen::VectorXd::Zero(n);
  if (n == 0) {
    summary.converged = true;
    summary.message = "no constraints";
    return summary;
  }
  const auto groups = friction_groups(problem);
  const Eigen::VectorXd diagonal = problem.compliance.diagonal();
  for (int i = 0; i < n; ++i)
    PROSTASIM_CHECK(diagonal[i] > 0, InternalError,
                    fmt::format("constraint row {} has zero compliance: it acts on nothing free", i));

  const BilateralBlock block = make_bilateral_block(problem, options);
  summary.block_rows = static_cast<int>(block.rows.size());
  Eigen::VectorXd block_values(summary.block_rows);

  // Current constraint values, updated incrementally as each multiplier changes.
  Eigen::VectorXd g = problem.free_value + problem.compliance * lambda;
  auto update = [&](int i, double new_lambda) {
    const double change = new_lambda - lambda[i];
    if (change != 0.0) {
      g += problem.compliance.col(i) * change;
      lambda[i] = new_lambda;
    }
  };

  for (summary.iterations = 1; summary.iterations <= options.max_iterations; ++summary.iterations) {
    double largest_change = 0.0;
    for (int i = 0; i < n; ++i) {
      const ConstraintKind kind = problem.kinds[i];
      if (kind == ConstraintKind::friction) continue;  // handled with their normal row
      if (kind == ConstraintKind::bilateral && !block.rows.empty()) {
        // The whole block at the place of its first row: g_b -> (1 - relaxation) g_b.
        if (i != block.rows.front()) continue;
        for (int a = 0; a < summary.block_rows; ++a) block_values[a] = g[block.rows[a]];
        const Eigen::VectorXd change = -options.relaxation * block.lu.solve(block_values);
        g += block.columns * change;
        for (int a = 0; a < summary.block_rows; ++a) lambda[block.rows[a]] += change[a];
        largest_change = std::max(largest_change, options.relaxation * block_values.lpNorm<Eigen::Infinity>());
        continue;
      }
      const double old = lambda[i];
      double value = old - options.relaxation * g[i] / diagonal[i];
      if (kind == ConstraintKind::unilateral) value = std::max(0.0, value);
      update(i, value);
      largest_change = std::max(largest_change, std::abs(value - old) * diagonal[i]);

      const auto& tangents = groups[static_cast<std::size_t>(i)];
      if (tangents.empty()) continue;
      // Unconstrained Gauss-Seidel updates of the tangents, then projection onto the disc.
      std::vector<double> proposed;
      double norm_squared = 0.0;
      for (int t : tangents) {
        const double v = lambda[t] - options.relaxation * g[t] / diagonal[t];
        proposed.push_back(v);
        norm_squared += v * v;
      }
      const double limit = problem.friction_coefficient[tangents.front()] * lambda[i];
      const double norm = std::sqrt(norm_squared);
      const double shrink = norm > limit && norm > 0 ? limit / norm : 1.0;
      for (std::size_t k = 0; k < tangents.size(); ++k) {
        const int t = tangents[k];
        const double before = lambda[t];
        update(t, proposed[k] * shrink);
        largest_change = std::max(largest_change, std::abs(lambda[t] - before) * diagonal[t]);
      }
    }
    if (largest_change < options.tolerance) {
      summary.residual = constraint_violation(problem, lambda);
      if (summary.residual < 10 * options.tolerance + 1e-12) {
        summary.converged = true;
        break;
      }
    }
  }
  if (!summary.converged) {
    summary.iterations = std::min(summary.iterations, options.max_iterations);
    summary.residual = constraint_violation(problem, lambda);
    summary.converged = summary.residual < 10 * options.tolerance + 1e-12;
  }
  summary.message = block.note + (summary.converged
                                      ? fmt::format("converged in {} sweeps (violation {:.2e} mm)",
                                                    summary.iterations, summary.residual)
                                      : fmt::format("NOT converged after {} sweeps: violation {:.2e} mm",
                                                    summary.iterations, summary.residual));
  summary.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace prostasim::contact
