#pragma once
// Direct solver for the stiffness of a serial chain of beams: block tridiagonal with 6x6 blocks
// (one per node), factorised by block LU in O(nodes). For the needle's ~200 DOFs this is ~100x
// faster than a general sparse LU, which spends its time ordering and on symbolic work.
// No pivoting across blocks: the chain's tangent stiffness is (near) positive definite once
// one node is clamped, so the Schur complements stay well conditioned; each diagonal block is
// pivoted internally.
#include <vector>

#include <Eigen/Dense>

namespace prostasim::needle {

class BeamChainFactorization {
 public:
  using Block = Eigen::Matrix<double, 6, 6>;

  // diagonal[i] = A(i, i); lower[i] = A(i+1, i); upper[i] = A(i, i+1), for n blocks.
  // Throws InternalError when a pivot block is singular.
  void compute(const std::vector<Block>& diagonal, const std::vector<Block>& lower,
               const std::vector<Block>& upper);

  // A^-1 rhs for rhs with 6n rows and any number of columns.
  Eigen::MatrixXd solve(const Eigen::MatrixXd& rhs) const;

  // The same in place. Why: compliance blocks are ~100 kB; allocating fresh ones per solve
  // made glibc return and re-fault the pages every call, costing more than the arithmetic.
  void solve_in_place(Eigen::Ref<Eigen::MatrixXd> rhs_then_solution) const;

  int block_count() const { return static_cast<int>(pivot_inverses_.size()); }

 private:
  // S_i^-1 with S_i = D_i - L_{i-1} G_{i-1}: explicit 6x6 inverses turn every solve into small
  // matrix products (several times faster than triangular solves with many right sides).
  std::vector<Block> pivot_inverses_;
  std::vector<Block> lower_;                        // L_i = A(i+1, i)
  std::vector<Block> gains_;                        // G_i = S_i^-1 U_i
};

}  // namespace prostasim::needle
