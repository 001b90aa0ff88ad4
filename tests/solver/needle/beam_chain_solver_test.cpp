// The block-tridiagonal chain solver against a dense LU of the same matrix.
#include <gtest/gtest.h>

#include "prostasim/needle/beam_chain_solver.hpp"
#include "prostasim/pipeline/errors.hpp"

using namespace prostasim;
using Block = needle::BeamChainFactorization::Block;

TEST(BeamChainSolver, MatchesDenseLu) {
  const int n = 12;
  std::srand(7);
  std::vector<Block> d(n), l(n - 1), u(n - 1);
  for (int i = 0; i < n; ++i) d[i] = 8.0 * Block::Identity() + Block::Random();
  for (int i = 0; i + 1 < n; ++i) {
    l[i] = Block::Random();
    u[i] = Block::Random();  // not symmetric: the beam tangent is not either
  }
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(6 * n, 6 * n);
  for (int i = 0; i < n; ++i) a.block<6, 6>(6 * i, 6 * i) = d[i];
  for (int i = 0; i + 1 < n; ++i) {
    a.block<6, 6>(6 * (i + 1), 6 * i) = l[i];
    a.block<6, 6>(6 * i, 6 * (i + 1)) = u[i];
  }
  needle::BeamChainFactorization chain;
  chain.compute(d, l, u);
  const Eigen::MatrixXd b = Eigen::MatrixXd::Random(6 * n, 5);
  const Eigen::MatrixXd x = chain.solve(b);
  EXPECT_LT((x - a.partialPivLu().solve(b)).norm(), 1e-12 * x.norm());
  EXPECT_LT((a * x - b).norm(), 1e-12 * b.norm());
  // In place, into a block with an outer stride (as the needle's compliance does).
  Eigen::MatrixXd padded = Eigen::MatrixXd::Zero(6 * n + 6, 5);
  padded.bottomRows(6 * n) = b;
  chain.solve_in_place(padded.bottomRows(6 * n));
  EXPECT_LT((padded.bottomRows(6 * n) - x).norm(), 1e-14 * x.norm());
}

TEST(BeamChainSolver, RefusesASingularChain) {
  // A free-floating chain (nothing clamped) has rigid modes: a singular pivot.
  std::vector<Block> d(2, Block::Identity()), l(1, -Block::Identity()), u(1, -Block::Identity());
  needle::BeamChainFactorization chain;
  EXPECT_THROW(chain.compute(d, l, u), prostasim::pipeline::InternalError);
}
