#pragma once
// The inverse of the insertion: the plan whose simulated tip ends on the target's simulated
// (deformed) position. Levenberg-Marquardt on the active variables, started from the straight
// line to the undeformed target, with the Jacobian from forward finite differences of the
// forward model and Broyden updates between them (a forward run per iteration; a fresh
// finite-difference Jacobian when a step fails). Residual: the 3 components of tip - target (mm)
// and, per avoided organ, max(0, margin - clearance) (mm); variables stay in their ranges
// (projected steps).
//
// Active variables: the depth, and per in-plane direction (along / lateral) the entry offset
// while the straight-line plan's offset is inside its range, else the tilt (the offset held at
// its bound); bevel_deg too with steer_bevel (then the system is underdetermined and a small
// damping toward the start keeps the step short).
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "prostasim/planning/planning_forward.hpp"
#include "prostasim/planning/planning_targets.hpp"

namespace prostasim::planning {

struct PlanIteration {
  int iteration = 0;
  double miss_mm = 0.0;  // |tip - target| after the iteration
  double residual_mm = 0.0;  // norm of the whole residual (miss and margin violations)
  bool accepted = false;
  double damping = 0.0;
};

struct PlanResult {
  PlanningTarget target;
  PlanVariables straight;              // the straight-line plan
  InsertionOutcome straight_outcome;   // ... simulated
  PlanVariables plan;                  // the planned variables
  InsertionOutcome outcome;            // ... simulated
  std::vector<int> active;             // variable indices the planner changed
  bool reached = false;                // miss <= accept_mm and every margin kept
  std::string status;                  // "reached" or "unreachable"
  // An unreachable target's binding constraints (variables at a bound, organ margins at their
  // limit); empty when reached. at_bounds: the variables at a bound whatever the verdict.
  std::vector<std::string> binding;
  std::vector<std::string> at_bounds;
  int iterations = 0;
  int forward_runs = 0;                // runs for this target (straight line included)
  double seconds = 0.0;                // wall time of this target's planning
  std::vector<PlanIteration> history;
  double miss_mm() const { return outcome.miss_mm().norm(); }
  double straight_miss_mm() const { return straight_outcome.miss_mm().norm(); }
};

PlanResult plan_insertion(PlanningForward& forward, const PlanningTarget& target);

nlohmann::json to_json(const PlanResult& result);

}  // namespace prostasim::planning
