#include "prostasim/fem/static_solver.hpp"

#include <algorithm>

#include "prostasim/fem/system_assembler.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/timing.hpp"

namespace prostasim::fem {
namespace {

SolveSummary fail(SolveStatus status, std::string message, const pipeline::Stopwatch& clock) {
  SolveSummary s;
  s.status = status;
  s.message = std::move(message);
  s.seconds = clock.seconds();
  return s;
}

}  // namespace

StaticResult solve_static(const ElasticBody& body, const DirichletBoundary& boundary,
                          const Eigen::VectorXd& external_force_mN, const StaticOptions& options) {
  pipeline::Stopwatch clock;
  StaticResult result;
  const int n = body.node_count();
  const Eigen::VectorXd f_ext =
      external_force_mN.size() ? external_force_mN : Eigen::VectorXd::Zero(3 * n);
  PROSTASIM_CHECK(f_ext.size() == 3 * n, pipeline::InternalError, "external force has the wrong size");
  const DofMap dofs = boundary.make_dof_map(n);
  result.displacement_mm = Eigen::VectorXd::Zero(3 * n);
  if (dofs.free_count() == 0) {
    result.displacement_mm = boundary.prescribed_vector(n);
    result.summary.message = "no free DOFs";
    body.internal_force(result.displacement_mm, result.reaction_force_mN);
    result.reaction_force_mN -= f_ext;
    return result;
  }
  SystemAssembler assembler(body, dofs);
  SparseMatrix K = assembler.make_matrix();
  auto factor = make_sparse_cholesky(options.cholesky);
  Eigen::VectorXd f_int;
  Eigen::VectorXd& u = result.displacement_mm;

  const int load_steps = body.is_linear() ? 1 : std::max(1, options.load_steps);
  int total_iterations = 0;
  double last_residual = 0.0;
  for (int step = 1; step <= load_steps; ++step) {
    const double scale = static_cast<double>(step) / load_steps;
    // Dirichlet increment of this load step, applied through the tangent (a linearised
    // predictor) rather than by moving boundary nodes alone, which can invert the elements next
    // to them under large prescribed rotations.
    const Eigen::VectorXd prescribed = boundary.prescribed_vector(n, scale);
    Eigen::VectorXd increment = Eigen::VectorXd::Zero(3 * n);
    for (int d = 0; d < 3 * n; ++d)
      if (!dofs.is_free(d)) increment[d] = prescribed[d] - u[d];
    double first_residual = -1.0;
    const int max_iterations = body.is_linear() ? 1 : options.max_newton_iterations;
    bool converged = false;
    bool force_current = false;  // f_int already evaluated at u (by the line search)
    for (int it = 0; it < max_iterations; ++it) {
      if (!force_current && !body.internal_force(u, f_int))
        return result.summary = fail(SolveStatus::inverted_element,
                                     "an element is inverted at load step " + std::to_string(step),
                                     clock),
               result;
      force_current = false;
      Eigen::VectorXd r_full = scale * f_ext - f_int;
      if (it == 0 && increment.squaredNorm() > 0.0) {
        Eigen::VectorXd coupling;
        body.apply_stiffness(u, increment, coupling);
        r_full -= coupling;
      }
      const Eigen::VectorXd r = dofs.restrict_to_free(r_full);
      const double norm = r.norm();
      if (first_residual < 0.0) first_residual = norm;
      // Round-off of the element forces scales with the forces themselves (reactions included).
      const double reference = std::max(first_residual, f_int.norm());
      last_residual = reference > 0.0 ? norm / reference : 0.0;
      if (!body.is_linear() && it > 0 &&
          (norm <= options.newton_tolerance * reference || norm == 0.0)) {
        converged = true;
        break;
      }
      assembler.assemble_stiffness(u, K);
      SolveSummary s = factor->factorise(K);
      if (!s.ok() && !body.is_linear() && s.status == SolveStatus::not_positive_definite) {
        // The exact tangent of a strongly compressed state can be indefinite; the rest
        // stiffness is positive definite, and the line search below keeps its (modified Newton)
        // step from inverting elements or increasing the residual.
        assembler.assemble_stiffness(Eigen::VectorXd::Zero(3 * n), K);
        s = factor->factorise(K);
        ++result.rest_tangent_iterations;
      }
      if (!s.ok()) return result.summary = s, result.summary.seconds = clock.seconds(), result;
      Eigen::VectorXd du;
      s = factor->solve(r, du);
      if (!s.ok()) return result.summary = s, result.summary.seconds = clock.seconds(), result;
      Eigen::VectorXd du_full = Eigen::VectorXd::Zero(3 * n);
      dofs.scatter_free(du, du_full);
      ++total_iterations;
      if (body.is_linear()) {
        u += du_full;
        if (it == 0) u += increment;
        converged = true;
        last_residual = s.residual;
        continue;
      }
      // Backtracking: the first iteration of a load step moves the boundary too, and its
      // residual (a linearised prediction) is not comparable with later ones, so only
      // inversions are refused there.
      const Eigen::VectorXd u_from = it == 0 ? Eigen::VectorXd(u + increment) : u;
      double alpha = 1.0;
      for (int halving = 0;; ++halving) {
        u = u_from + alpha * du_full;
        const bool inverted = !body.internal_force(u, f_int);
        bool accept = !inverted;
        if (accept && it > 0) {
          const double trial = dofs.restrict_to_free(scale * f_ext - f_int).norm();
          accept = trial <= (1.0 - 1e-4 * alpha) * norm;
        }
        if (accept || halving == options.max_step_halvings) {
          if (inverted)
            return result.summary = fail(SolveStatus::inverted_element,
                                         "an element inverts at load step " + std::to_string(step) +
                                             " however short the Newton step (halved " +
                                             std::to_string(halving) + " times): " +
                                             describe(body.most_compressed_element(u), body.mesh()) +
                                             "; use more load steps",
                                         clock),
                   result;
          force_current = true;
          break;
        }
        alpha *= 0.5;
        ++result.step_halvings;
      }
    }
    if (!converged)
      return result.summary = fail(SolveStatus::not_converged,
                                   "Newton did not converge in " +
                                       std::to_string(options.max_newton_iterations) +
                                       " iterations at load step " + std::to_string(step) +
                                       " (relative residual " + std::to_string(last_residual) + ")",
                                   clock),
             result;
  }
  body.internal_force(u, f_int);
  result.reaction_force_mN = f_int - f_ext;
  result.factor = factor->info();
  result.summary.iterations = total_iterations;
  result.summary.residual = last_residual;
  result.summary.message = body.is_linear() ? "linear static solve"
                                            : "Newton converged in " +
                                                  std::to_string(total_iterations) + " iterations (" +
                                                  std::to_string(result.step_halvings) +
                                                  " line-search halvings, " +
                                                  std::to_string(result.rest_tangent_iterations) +
                                                  " on the rest stiffness)";
  result.summary.seconds = clock.seconds();
  return result;
}

}  // namespace prostasim::fem
