#pragma once
// "Executing" a plan: the planned variables of a plan.json run, unchanged, in another model or
// scenario (the twin's truth, or a corrected model), and the tip's error against the target's
// deformed position there. This is how a plan made on one model is checked against another.
#include <filesystem>
#include <vector>

#include <nlohmann/json.hpp>

#include "prostasim/planning/planning_forward.hpp"
#include "prostasim/planning/planning_targets.hpp"

namespace prostasim::planning {

struct PlannedInsertion {
  PlanningTarget target;
  PlanVariables plan;
};

// The targets and variables of a plan.json (prostasim-plan). InputError naming the file and the
// key when one is missing or not a number.
std::vector<PlannedInsertion> read_plan_file(const std::filesystem::path& path);

struct PlanExecution {
  PlannedInsertion planned;
  InsertionOutcome outcome;
  double error_mm() const { return outcome.miss_mm().norm(); }
};

// Runs every plan on the forward model (InputError when a target is not a soft material point of
// its mesh, or the plan cannot be run there).
std::vector<PlanExecution> execute_plans(PlanningForward& forward, const std::vector<PlannedInsertion>& plans);

nlohmann::json to_json(const std::vector<PlanExecution>& executions);

}  // namespace prostasim::planning
