#include "prostasim/needle/beam_chain_solver.hpp"

#include <string>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::needle {

void BeamChainFactorization::compute(const std::vector<Block>& diagonal,
                                     const std::vector<Block>& lower,
                                     const std::vector<Block>& upper) {
  const std::size_t n = diagonal.size();
  PROSTASIM_CHECK(n >= 1 && lower.size() + 1 == n && upper.size() + 1 == n, pipeline::InternalError,
                  "beam chain solver: block counts do not form a tridiagonal matrix");
  pivot_inverses_.clear();
  pivot_inverses_.reserve(n);
  lower_ = lower;
  gains_.assign(n > 0 ? n - 1 : 0, Block::Zero());
  Block schur = diagonal[0];
  for (std::size_t i = 0; i < n; ++i) {
    if (i > 0) schur = diagonal[i] - lower_[i - 1] * gains_[i - 1];
    const Eigen::PartialPivLU<Block> lu(schur);
    const auto d = lu.matrixLU().diagonal().cwiseAbs();
    PROSTASIM_CHECK(d.minCoeff() > 1e-13 * d.maxCoeff() && d.allFinite(), pipeline::InternalError,
                    "beam chain solver: singular pivot block at node " + std::to_string(i) +
                        " (is the chain clamped?)");
    pivot_inverses_.push_back(lu.inverse());
    if (i + 1 < n) gains_[i] = pivot_inverses_.back() * upper[i];
  }
}

Eigen::MatrixXd BeamChainFactorization::solve(const Eigen::MatrixXd& rhs) const {
  Eigen::MatrixXd x = rhs;
  solve_in_place(x);
  return x;
}

void BeamChainFactorization::solve_in_place(Eigen::Ref<Eigen::MatrixXd> x) const {
  const int n = block_count();
  PROSTASIM_CHECK(x.rows() == 6 * n, pipeline::InternalError,
                  "beam chain solver: right-hand side has the wrong number of rows");
  Eigen::MatrixXd y(6, x.cols());
  // Forward: S_i z_i = b_i - L_{i-1} z_{i-1}.
  for (int i = 0; i < n; ++i) {
    y = x.middleRows<6>(6 * i);
    if (i > 0) y.noalias() -= lower_[i - 1] * x.middleRows<6>(6 * (i - 1));
    x.middleRows<6>(6 * i).noalias() = pivot_inverses_[i] * y;
  }
  // Backward: x_i = z_i - G_i x_{i+1}.
  for (int i = n - 2; i >= 0; --i)
    x.middleRows<6>(6 * i).noalias() -= gains_[i] * x.middleRows<6>(6 * (i + 1));
}

}  // namespace prostasim::needle
