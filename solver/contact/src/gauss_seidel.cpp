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
void check_problem(const ConstraintProblem& problem, int compliance_rows, int compliance_cols) {
  const int n = problem.rows();
  PROSTASIM_CHECK(compliance_rows == n && compliance_cols == n &&
                      static_cast<int>(problem.kinds.size()) == n &&
                      static_cast<int>(problem.normal_row.size()) == n &&
                      static_cast<int>(problem.friction_coefficient.size()) == n,
                  pipeline::InternalError, fmt::format("constraint problem of {} rows has inconsistent sizes", n));
  for (int i = 0; i < n; ++i) {
    if (problem.kinds[i] != ConstraintKind::friction) continue;
    const int normal = problem.normal_row[i];
    PROSTASIM_CHECK(normal >= 0 && normal < n && problem.kinds[normal] == ConstraintKind::unilateral,
                    pipeline::InternalError, fmt::format("friction row {} has no unilateral normal row", i));
  }
}

// W's columns as the sweeps read them: the dense matrix's own, or asked for once and kept.
class ColumnReader {
 public:
  explicit ColumnReader(const Eigen::MatrixXd& dense) : dense_(&dense), n_(static_cast<int>(dense.rows())) {}
  explicit ColumnReader(ComplianceColumns& source)
      : source_(&source), n_(source.rows()), slot_(static_cast<std::size_t>(source.rows()), -1) {}
  Eigen::Map<const Eigen::VectorXd> column(int j) {
    using Column = Eigen::Map<const Eigen::VectorXd>;
    if (dense_) return Column(dense_->data() + static_cast<Eigen::Index>(j) * n_, n_);
    int& slot = slot_[static_cast<std::size_t>(j)];
    if (slot < 0) {
      slot = static_cast<int>(kept_.size());
      kept_.emplace_back(n_);
      source_->column(j, kept_.back());
    }
    return Column(kept_[static_cast<std::size_t>(slot)].data(), n_);
  }
  // g_free + W lambda.
  Eigen::VectorXd values(const ConstraintProblem& problem, const Eigen::VectorXd& lambda) {
    if (dense_) return problem.free_value + *dense_ * lambda;
    Eigen::VectorXd g = problem.free_value;
    for (int j = 0; j < n_; ++j)
      if (lambda[j] != 0.0) g += column(j) * lambda[j];
    return g;
  }
  int columns_read() const { return dense_ ? n_ : static_cast<int>(kept_.size()); }

 private:
  const Eigen::MatrixXd* dense_ = nullptr;
  ComplianceColumns* source_ = nullptr;
  int n_ = 0;
  std::vector<int> slot_;
  std::vector<Eigen::VectorXd> kept_;
};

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

BilateralBlock make_bilateral_block(const ConstraintProblem& problem, ColumnReader& w,
                                    const GaussSeidelOptions& options) {
  BilateralBlock block;
  if (!options.bilateral_block) return block;
  std::vector<int> rows;
  for (int i = 0; i < problem.rows(); ++i)
    if (problem.kinds[i] == ConstraintKind::bilateral) rows.push_back(i);
  // One bilateral row is its own point update: keep the point method's arithmetic.
  if (rows.size() < 2) return block;
  const int nb = static_cast<int>(rows.size());
  Eigen::MatrixXd columns(problem.rows(), nb);
  for (int c = 0; c < nb; ++c) columns.col(c) = w.column(rows[c]);
  Eigen::MatrixXd w_bb(nb, nb);
  for (int a = 0; a < nb; ++a)
    for (int c = 0; c < nb; ++c) w_bb(a, c) = columns(rows[a], c);
  block.lu.compute(w_bb);
  block.rcond = block.lu.rcond();
  if (!(block.rcond >= options.block_min_rcond) || !block.lu.matrixLU().allFinite()) {
    block.note = fmt::format("bilateral block singular (rcond {:.1e}), point updates; ", block.rcond);
    return block;
  }
  block.columns = std::move(columns);
  block.rows = std::move(rows);
  block.note = fmt::format("block Gauss-Seidel ({} bilateral rows direct, rcond {:.1e}), ",
                           block.rows.size(), block.rcond);
  return block;
}
// The largest violation of the row conditions given g = g_free + W lambda.
double violation(const ConstraintProblem& problem, const Eigen::VectorXd& g, const Eigen::VectorXd& lambda) {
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

// working_set false: every sweep visits every row and g is kept for all rows. true: the sweeps
// visit a working set (the bilateral rows, the contacts that push or penetrate, their friction
// rows) and keep g on it only; when the set has converged, g is formed afresh for all rows and
// the open rows that now penetrate join it (rows that stay open would not move in a sweep). Rows
// of the set are swept in the same order with the same arithmetic as without the set.
GaussSeidelSummary solve(const ConstraintProblem& problem, ColumnReader& w, const Eigen::VectorXd& diagonal,
                         Eigen::VectorXd& lambda, const GaussSeidelOptions& options, bool working_set,
                         std::chrono::steady_clock::time_point start) {
  const int n = problem.rows();
  GaussSeidelSummary summary;
  if (lambda.size() != n) lambda = Eigen::VectorXd::Zero(n);
  if (n == 0) {
    summary.converged = true;
    summary.message = "no constraints";
    return summary;
  }
  const auto groups = friction_groups(problem);
  for (int i = 0; i < n; ++i)
    PROSTASIM_CHECK(diagonal[i] > 0, pipeline::InternalError,
                    fmt::format("constraint row {} has zero compliance: it acts on nothing free", i));

  const BilateralBlock block = make_bilateral_block(problem, w, options);
  summary.block_rows = static_cast<int>(block.rows.size());
  Eigen::VectorXd block_values(summary.block_rows);

  // Current constraint values, updated incrementally as each multiplier changes.
  Eigen::VectorXd g = w.values(problem, lambda);
  std::vector<int> swept;  // ascending
  std::vector<char> in_set(static_cast<std::size_t>(n), working_set ? 0 : 1);
  auto join = [&](int i) {  // a friction row joins with its normal row and the normal's other tangents
    const int normal = problem.kinds[i] == ConstraintKind::friction ? problem.normal_row[i] : i;
    if (in_set[normal]) return;
    in_set[normal] = 1;
    swept.push_back(normal);
    for (int t : groups[static_cast<std::size_t>(normal)]) {
      in_set[t] = 1;
      swept.push_back(t);
    }
  };
  for (int i = 0; i < n; ++i) {
    const ConstraintKind kind = problem.kinds[i];
    if (!working_set)
      swept.push_back(i);
    else if (kind == ConstraintKind::bilateral || lambda[i] != 0.0 ||
             (kind == ConstraintKind::unilateral && g[i] < 0.0))
      join(i);
  }
  std::sort(swept.begin(), swept.end());
  auto update = [&](int i, double new_lambda) {
    const double change = new_lambda - lambda[i];
    if (change != 0.0) {
      const auto column = w.column(i);
      if (!working_set)
        g += column * change;
      else
        for (int k : swept) g[k] += column[k] * change;
      lambda[i] = new_lambda;
    }
  };

  for (summary.iterations = 1; summary.iterations <= options.max_iterations; ++summary.iterations) {
    double largest_change = 0.0;
    for (int i : swept) {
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
      const Eigen::VectorXd fresh = w.values(problem, lambda);
      summary.residual = violation(problem, fresh, lambda);
      const std::size_t kept = swept.size();
      for (int i = 0; i < n && working_set; ++i)
        if (!in_set[i] && problem.kinds[i] == ConstraintKind::unilateral && fresh[i] < 0.0) join(i);
      const bool grown = swept.size() > kept;
      if (grown) {
        // The joining rows' values were not kept: take them afresh.
        for (std::size_t k = kept; k < swept.size(); ++k) g[swept[k]] = fresh[swept[k]];
        std::sort(swept.begin(), swept.end());
      }
      if (!grown && summary.residual < 10 * options.tolerance + 1e-12) {
        summary.converged = true;
        break;
      }
    }
  }
  if (!summary.converged) {
    summary.iterations = std::min(summary.iterations, options.max_iterations);
    summary.residual = violation(problem, w.values(problem, lambda), lambda);
    summary.converged = summary.residual < 10 * options.tolerance + 1e-12;
  }
  summary.message = block.note + (summary.converged
                                      ? fmt::format("converged in {} sweeps (violation {:.2e} mm)",
                                                    summary.iterations, summary.residual)
                                      : fmt::format("NOT converged after {} sweeps: violation {:.2e} mm",
                                                    summary.iterations, summary.residual));
  summary.columns_read = w.columns_read();
  summary.swept_rows = static_cast<int>(swept.size());
  summary.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}
}  // namespace

double constraint_violation(const ConstraintProblem& problem, const Eigen::VectorXd& lambda) {
  return violation(problem, problem.free_value + problem.compliance * lambda, lambda);
}

GaussSeidelSummary solve_projected_gauss_seidel(const ConstraintProblem& problem,
                                                Eigen::VectorXd& lambda,
                                                const GaussSeidelOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  check_problem(problem, static_cast<int>(problem.compliance.rows()), static_cast<int>(problem.compliance.cols()));
  ColumnReader w(problem.compliance);
  return solve(problem, w, problem.compliance.diagonal(), lambda, options, false, start);
}

GaussSeidelSummary solve_projected_gauss_seidel(const ConstraintProblem& problem, ComplianceColumns& columns,
                                                Eigen::VectorXd& lambda, const GaussSeidelOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  check_problem(problem, columns.rows(), static_cast<int>(columns.diagonal().size()));
  ColumnReader w(columns);
  return solve(problem, w, columns.diagonal(), lambda, options, true, start);
}

}  // namespace prostasim::contact
