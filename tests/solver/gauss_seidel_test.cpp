// Projected Gauss-Seidel against problems whose solution is known in closed form.
#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Dense>

#include "prostasim/solver/gauss_seidel.hpp"

using namespace prostasim;

TEST(ProjectedGaussSeidel, BilateralRowsSolveTheLinearSystem) {
  ConstraintProblem problem;
  problem.add_row(ConstraintKind::bilateral, 1.0);
  problem.add_row(ConstraintKind::bilateral, -2.0);
  problem.compliance = (Eigen::Matrix2d() << 2.0, 0.5, 0.5, 1.0).finished();
  Eigen::VectorXd lambda;
  const auto summary = solve_projected_gauss_seidel(problem, lambda);
  ASSERT_TRUE(summary.converged) << summary.message;
  const Eigen::Vector2d exact = problem.compliance.ldlt().solve(-problem.free_value);
  EXPECT_NEAR((lambda - exact).norm(), 0.0, 1e-8);
}

TEST(ProjectedGaussSeidel, UnilateralContactPushesOnlyWherePenetrating) {
  // Two contacts: one penetrating by 1 mm, one open by 0.5 mm; uncoupled compliances.
  ConstraintProblem problem;
  problem.add_row(ConstraintKind::unilateral, -1.0);
  problem.add_row(ConstraintKind::unilateral, 0.5);
  problem.compliance = Eigen::Matrix2d::Identity() * 0.25;
  Eigen::VectorXd lambda;
  const auto summary = solve_projected_gauss_seidel(problem, lambda);
  ASSERT_TRUE(summary.converged);
  EXPECT_NEAR(lambda[0], 4.0, 1e-9);  // closes the gap exactly: 0.25 * 4 = 1
  EXPECT_EQ(lambda[1], 0.0);           // never pulls
}

TEST(ProjectedGaussSeidel, CoupledContactsReachComplementarity) {
  // Pushing contact 0 lifts contact 1 clear of the obstacle: lambda_1 must be zero.
  ConstraintProblem problem;
  problem.add_row(ConstraintKind::unilateral, -1.0);
  problem.add_row(ConstraintKind::unilateral, -0.1);
  problem.compliance = (Eigen::Matrix2d() << 1.0, 0.5, 0.5, 1.0).finished();
  Eigen::VectorXd lambda;
  const auto summary = solve_projected_gauss_seidel(problem, lambda);
  ASSERT_TRUE(summary.converged);
  EXPECT_NEAR(lambda[0], 1.0, 1e-8);
  EXPECT_NEAR(lambda[1], 0.0, 1e-8);
  const Eigen::VectorXd g = problem.free_value + problem.compliance * lambda;
  EXPECT_NEAR(g[0], 0.0, 1e-8);
  EXPECT_GT(g[1], 0.0);
}

TEST(ProjectedGaussSeidel, CoulombFrictionSticksBelowAndSlipsAboveTheLimit) {
  for (double mu : {0.1, 10.0}) {
    ConstraintProblem problem;
    const int normal = problem.add_row(ConstraintKind::unilateral, -1.0);
    problem.add_row(ConstraintKind::friction, 0.3, normal, mu);
    problem.compliance = Eigen::Matrix2d::Identity();
    Eigen::VectorXd lambda;
    const auto summary = solve_projected_gauss_seidel(problem, lambda);
    ASSERT_TRUE(summary.converged) << summary.message;
    EXPECT_NEAR(lambda[0], 1.0, 1e-9);
    // Sticking needs |lambda_t| = 0.3; the limit is mu * 1.
    EXPECT_NEAR(lambda[1], -std::min(0.3, mu), 1e-9);
  }
}

TEST(ProjectedGaussSeidel, ReportsNonConvergenceInsteadOfHidingIt) {
  ConstraintProblem problem;
  problem.add_row(ConstraintKind::bilateral, 1.0);
  problem.add_row(ConstraintKind::bilateral, 1.0);
  problem.compliance = (Eigen::Matrix2d() << 1.0, 0.999, 0.999, 1.0).finished();
  Eigen::VectorXd lambda;
  GaussSeidelOptions options;
  options.max_iterations = 3;
  const auto summary = solve_projected_gauss_seidel(problem, lambda, options);
  EXPECT_FALSE(summary.converged);
  EXPECT_NE(summary.message.find("NOT converged"), std::string::npos);
  EXPECT_GT(summary.residual, 1e-6);
}
