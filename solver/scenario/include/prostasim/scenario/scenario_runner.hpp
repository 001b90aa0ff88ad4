#pragma once
// Steps a scenario: one tissue backend and an ordered list of actors (scenario_actor.hpp), the
// same code path for indentation, insertion and both together.
//
// Per step: actors begin_step -> tissue predict (free motion) -> actors add rows -> W = tissue
// block of all rows + actors' own blocks -> projected Gauss-Seidel -> tissue correct, actors
// apply their multipliers -> tissue commit -> actors end_step. Nonlinear tissue repeats the
// round (rows -> W -> Gauss-Seidel -> correct) about the equilibrium with the previous round's
// forces (TissueBackend::begin_constraint_round) before the actors take the multipliers.
#include <string>
#include <vector>

#include "prostasim/contact/gauss_seidel.hpp"
#include "prostasim/scenario/constraint_rounds.hpp"
#include "prostasim/scenario/scenario_actor.hpp"
#include "prostasim/scenario/scenario_tissue.hpp"

namespace prostasim::scenario {

struct StepRecord {
  int step = 0;          // 1-based
  double time_s = 0.0;   // at the end of the step
  int rows = 0;
  contact::GaussSeidelSummary gauss_seidel;
  fem::SolveSummary tissue;   // the free-motion solve
  double solve_s = 0.0;       // tissue predict + correct + commit
  double constraint_s = 0.0;  // rows, compliance, Gauss-Seidel, actors
  std::vector<ActorValues> actor_values;  // one per actor
  int constraint_rounds = 1;     // rounds of rows -> Gauss-Seidel -> correct (gauss_seidel: all rounds)
  double round_change_mm = 0.0;  // the last further round's change (ConstraintRoundOptions)
};

struct ScenarioRunSummary {
  int steps = 0;
  int unconverged_steps = 0;     // Gauss-Seidel above tolerance
  int first_unconverged_step = 0;
  double worst_gs_residual_mm = 0.0;
  int max_gs_iterations = 0;
  int max_rows = 0;
  double solve_s = 0.0;
  double constraint_s = 0.0;
  double gauss_seidel_s = 0.0;
  int constraint_rounds = 0;        // summed over steps (== steps for linear tissue)
  int max_constraint_rounds = 0;
  int round_limited_steps = 0;      // steps that ended at max_rounds above the tolerance
  double worst_round_change_mm = 0.0;
};

class ScenarioRunner {
 public:
  ScenarioRunner(TissueBackend& tissue, std::vector<ScenarioActor*> actors,
                 contact::GaussSeidelOptions gauss_seidel = {}, ConstraintRoundOptions rounds = {});
  // Declares the actors' nodes (and `observed_nodes`, e.g. markers) to the tissue, initialises it
  // and the actors. Throws InternalError when the factorisation fails; actors throw InputError.
  fem::SolveSummary initialize(const std::vector<int>& observed_nodes = {});
  // One step; a failed tissue solve throws InternalError naming the step. An unconverged
  // Gauss-Seidel is recorded (record.gauss_seidel.converged == false), never hidden.
  StepRecord step();

  TissueBackend& tissue() { return *tissue_; }
  const std::vector<ScenarioActor*>& actors() const { return actors_; }
  const ScenarioRunSummary& summary() const { return summary_; }

 private:
  TissueBackend* tissue_;
  std::vector<ScenarioActor*> actors_;
  contact::GaussSeidelOptions gauss_seidel_;
  ScenarioRunSummary summary_;
  ConstraintRoundOptions rounds_;

  // Rows of every actor at the tissue's current state, W, Gauss-Seidel, tissue correct(); sets
  // record.rows and record.gauss_seidel, fills ranges, returns the rows' multipliers.
  Eigen::VectorXd solve_constraint_round(StepRecord& record, std::vector<std::pair<int, int>>& ranges);
};

}  // namespace prostasim::scenario
