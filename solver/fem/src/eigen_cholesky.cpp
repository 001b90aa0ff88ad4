#include <Eigen/SparseCholesky>

#include <cmath>

#include "prostasim/fem/sparse_cholesky.hpp"
#include "prostasim/pipeline/timing.hpp"

namespace prostasim::fem {
namespace {

// Eigen's simplicial factorisations (AMD ordering): slow on 3D meshes but dependency-free.
template <typename Factorisation>
class EigenCholesky final : public SparseCholesky {
 public:
  EigenCholesky(const CholeskyOptions& options, bool is_ldlt)
      : SparseCholesky(options), is_ldlt_(is_ldlt) {
    info_.backend = to_string(options.backend);
    info_.ordering = "amd";
  }

  SolveSummary analyse(const SparseMatrix& A) override {
    pipeline::Stopwatch clock;
    SolveSummary summary;
    if (A.rows() != A.cols() || A.rows() == 0) {
      summary.status = SolveStatus::invalid_input;
      summary.message = "matrix must be square and non-empty";
      return summary;
    }
    factorisation_.analyzePattern(A);
    factorised_ = false;
    analysed_rows_ = static_cast<int>(A.rows());
    analysed_nnz_ = A.nonZeros();
    info_.rows = analysed_rows_;
    info_.matrix_nonzeros_lower = (A.nonZeros() + A.rows()) / 2;
    info_.analyse_seconds = summary.seconds = clock.seconds();
    summary.message = "analysed with amd";
    return summary;
  }

  SolveSummary factorise(const SparseMatrix& A) override {
    pipeline::Stopwatch clock;
    SolveSummary summary;
    if (analysed_rows_ != A.rows() || analysed_nnz_ != A.nonZeros()) {
      summary = analyse(A);
      if (!summary.ok()) return summary;
    }
    factorised_ = false;
    factorisation_.factorize(A);
    summary.seconds = info_.factorise_seconds = clock.seconds();
    bool positive = factorisation_.info() == Eigen::Success;
    if (positive && is_ldlt_) positive = pivots_positive();
    if (!positive) {
      summary.status = SolveStatus::not_positive_definite;
      summary.message = "matrix is not positive definite (Eigen " + info_.backend +
                        "): unconstrained rigid motion, inverted element or bad parameters";
      return summary;
    }
    info_.factor_nonzeros = factor_nonzeros();
    keep_matrix(A);
    factorised_ = true;
    summary.iterations = 1;
    summary.message = "factorised";
    return summary;
  }

  SolveSummary solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) override {
    return solve_any(b, x);
  }
  SolveSummary solve(const Eigen::MatrixXd& B, Eigen::MatrixXd& X) override {
    return solve_any(B, X);
  }

 private:
  template <typename Dense>
  SolveSummary solve_any(const Dense& B, Dense& X) {
    pipeline::Stopwatch clock;
    SolveSummary summary;
    if (!factorised_ || B.rows() != analysed_rows_) {
      summary.status = SolveStatus::invalid_input;
      summary.message = factorised_ ? "right-hand side has the wrong size" : "no factorisation";
      return summary;
    }
    X = factorisation_.solve(B);
    record_residual(B, X, summary);
    summary.iterations = 1;
    summary.seconds = clock.seconds();
    if (!X.allFinite()) {
      summary.status = SolveStatus::numerical_failure;
      summary.message = "solution contains NaN or Inf";
    }
    return summary;
  }

  bool pivots_positive() const;
  long long factor_nonzeros() const;

  Factorisation factorisation_;
  bool is_ldlt_;
  int analysed_rows_ = 0;
  Eigen::Index analysed_nnz_ = 0;
};

using Ldlt = Eigen::SimplicialLDLT<SparseMatrix, Eigen::Lower>;
using Llt = Eigen::SimplicialLLT<SparseMatrix, Eigen::Lower>;

template <>
bool EigenCholesky<Ldlt>::pivots_positive() const {
  // LDL^T also factors indefinite matrices: a non-positive pivot means A is not SPD.
  return factorisation_.vectorD().minCoeff() > 0.0;
}
template <>
bool EigenCholesky<Llt>::pivots_positive() const { return true; }
template <>
long long EigenCholesky<Ldlt>::factor_nonzeros() const {
  return static_cast<long long>(factorisation_.matrixL().nestedExpression().nonZeros()) +
         analysed_rows_;
}
template <>
long long EigenCholesky<Llt>::factor_nonzeros() const {
  return static_cast<long long>(factorisation_.matrixL().nestedExpression().nonZeros());
}

}  // namespace

std::unique_ptr<SparseCholesky> make_eigen_cholesky(const CholeskyOptions& options) {
  if (options.backend == CholeskyBackend::eigen_simplicial_llt)
    return std::make_unique<EigenCholesky<Llt>>(options, false);
  return std::make_unique<EigenCholesky<Ldlt>>(options, true);
}

}  // namespace prostasim::fem
