#pragma once
// Static equilibrium f_int(u) = f_ext with Dirichlet conditions eliminated. Linear: one
// factorisation and one solve. Corotational: Newton on the exact tangent (numeric
// refactorisation reusing the symbolic analysis), prescribed displacements applied in load steps.
#include "prostasim/fem/dirichlet_boundary.hpp"
#include "prostasim/fem/elastic_body.hpp"
#include "prostasim/fem/sparse_cholesky.hpp"

namespace prostasim::fem {

struct StaticOptions {
  CholeskyOptions cholesky;
  int load_steps = 1;                // corotational only
  int max_newton_iterations = 25;    // per load step
  double newton_tolerance = 1e-10;   // ||r_free|| relative to the first residual of a load step
};

struct StaticResult {
  Eigen::VectorXd displacement_mm;   // full, 3 per node
  Eigen::VectorXd reaction_force_mN; // f_int(u) - f_ext: the support forces on constrained DOFs
  SolveSummary summary;              // iterations = total Newton iterations (1 for linear)
  FactorInfo factor;
};

// external_force_mN: full vector or empty (no load).
StaticResult solve_static(const ElasticBody& body, const DirichletBoundary& boundary,
                          const Eigen::VectorXd& external_force_mN, const StaticOptions& options = {});

}  // namespace prostasim::fem
