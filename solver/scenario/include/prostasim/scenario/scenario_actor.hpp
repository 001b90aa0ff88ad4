#pragma once
// A scenario is an ordered list of actors on one tissue model (scenario_runner.hpp): the guide,
// the needle, ... Each step the runner asks every actor for constraint rows, couples them all in
// one compliance matrix and solves it with projected Gauss-Seidel:
//
//   row value after correction  g = g_free + W lambda,
//   W = H_t A_t^-1 H_t^T  (tissue, from the tissue's cached factor, all actors' rows together)
//     + sum over actors of the actor's own block H_a A_a^-1 H_a^T (its rows only).
//
// Sign convention: lambda is the force the row applies to the tissue along the tissue term's
// direction (mN); an actor body feels the opposite force through its own terms, which it builds
// into its block and its apply_multipliers. A rigid, prescribed actor (the guide) has no block.
//
// An actor's step, in the runner's order:
//   begin_step(t_next)              move prescribed parts to t_next; compute its own free motion
//   [tissue predicts its free motion]
//   add_constraints(tissue, rows)   rows with their free values g_free (both free motions),
//                                   tissue terms, kinds, warm-start multipliers, own block
//   [runner solves W lambda with Gauss-Seidel, corrects the tissue]
//   apply_multipliers(tissue, l)    l: this actor's rows' multipliers, in the order it added them
//   [tissue commits]
//   end_step(tissue)                state at t_next: record, check penetration
//
// Applied loads (known forces, not solved rows: e.g. the needle's shaft friction). An actor adds
// them with add_load; the runner asks the tissue for the compliance of rows and loads together,
// shifts the rows' free values by the tissue's response to the loads (g_free += W_row,load f),
// and passes rows and loads to the tissue's correction with the loads' forces appended to lambda.
// The actor applies the opposite force to its own body (in its free motion) itself.
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/contact/gauss_seidel.hpp"
#include "prostasim/scenario/scenario_tissue.hpp"

namespace prostasim::scenario {

class ConstraintAssembly {
 public:
  // Adds a row; returns its index (global over all actors of the step).
  // normal_row: for friction rows, the index of their unilateral row.
  int add_row(contact::ConstraintKind kind, double free_value_mm, double warm_start_lambda = 0.0,
              int normal_row = -1, double friction_coefficient = 0.0);
  // The row's tissue term: direction . sum_a weights[a] u(nodes[a]) (1 to 4 nodes).
  void set_tissue_term(int row, const std::vector<int>& nodes, const std::vector<double>& weights,
                       const Eigen::Vector3d& direction);
  // The actor's own compliance for rows [first_row, first_row + block.rows()) (added to W).
  void add_actor_block(int first_row, Eigen::MatrixXd block);
  // A known force of force_mN along direction on the tissue at the point
  // sum_a weights[a] x(nodes[a]) (1 to 4 nodes); returns its index among the step's loads.
  int add_load(const std::vector<int>& nodes, const std::vector<double>& weights, const Eigen::Vector3d& direction,
               double force_mN);

  int rows() const { return problem_.rows(); }
  const contact::ConstraintProblem& problem() const { return problem_; }
  const std::vector<TissueTerm>& tissue_terms() const { return terms_; }
  const Eigen::VectorXd& warm_start() const { return warm_start_; }
  const std::vector<std::pair<int, Eigen::MatrixXd>>& actor_blocks() const { return blocks_; }
  int loads() const { return static_cast<int>(load_forces_.size()); }
  // The loads' tissue terms, numbered rows() + k (after all rows), and their forces (mN).
  std::vector<TissueTerm> load_terms() const;
  const Eigen::VectorXd& load_forces() const { return load_forces_; }

  // The runner's assembly of W (tissue part given).
  contact::ConstraintProblem finish(Eigen::MatrixXd tissue_compliance) const;

 private:
  contact::ConstraintProblem problem_;
  std::vector<TissueTerm> terms_;
  Eigen::VectorXd warm_start_;
  std::vector<std::pair<int, Eigen::MatrixXd>> blocks_;
  std::vector<TissueTerm> load_terms_;  // row = index among the loads
  Eigen::VectorXd load_forces_;
};

// Values an actor reports per step (columns of force.csv and the like).
using ActorValues = std::vector<std::pair<std::string, double>>;

class ScenarioActor {
 public:
  virtual ~ScenarioActor() = default;
  virtual std::string name() const = 0;
  // Tissue nodes the actor's rows may use (the condensed mode knows only these) and nodes whose
  // displacement it reads outside rows.
  virtual std::vector<int> constraint_nodes() const { return {}; }
  virtual std::vector<int> observed_nodes() const { return {}; }
  // Called once after the tissue is initialised, at t = 0: validate the start (InputError).
  virtual void initialize(const TissueBackend& tissue) { (void)tissue; }
  virtual void begin_step(double time_next_s) = 0;
  virtual void add_constraints(const TissueBackend& tissue, ConstraintAssembly& rows) = 0;
  virtual void apply_multipliers(const TissueBackend& tissue, const Eigen::VectorXd& lambda) = 0;
  virtual void end_step(const TissueBackend& tissue) { (void)tissue; }
  // Per-step values (after end_step), same names every step.
  virtual ActorValues step_values() const { return {}; }
  // End-of-run summary for summary.json.
  virtual nlohmann::json summary() const { return nlohmann::json::object(); }
};

}  // namespace prostasim::scenario
