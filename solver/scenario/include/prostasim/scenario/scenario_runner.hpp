#pragma once
// Steps a scenario: one tissue backend and an ordered list of actors (scenario_actor.hpp), the
// same code path for indentation, insertion and both together.
//
// Per step: actors begin_step -> tissue predict (free motion) -> actors add rows -> W = tissue
// block of all rows + actors' own blocks -> projected Gauss-Seidel -> tissue correct, actors
// apply their multipliers -> tissue commit -> actors end_step.
#include <string>
#include <vector>

#include "prostasim/contact/gauss_seidel.hpp"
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
};

class ScenarioRunner {
 public:
  ScenarioRunner(TissueBackend& tissue, std::vector<ScenarioActor*> actors,
                 contact::GaussSeidelOptions gauss_seidel = {});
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
};

}  // namespace prostasim::scenario
