#pragma once
// An insertion plan: the decision variables and how they place the needle on the guide.
//
// The guide frame: `a` the scenario's needle axis (the guide's travel direction, toward the
// prostate), `along` the guide axis made orthogonal to a (+ toward the guide's tip), `lateral` =
// a x along. The entry is chosen on the guide: the point centre + offset_along * along +
// offset_lateral * lateral (centre: the guide axis point the scenario's needle starts above),
// from which the needle leaves the guide along its direction d = normalise(a + tan(tilt_along)
// along + tan(tilt_lateral) lateral); its tip starts inside_guide_mm inside the guide's surface
// on that line, as the scenario's needle does. The needle then cuts depth_mm of tissue with its
// bevel at bevel_deg (about its axis, from the scenario's bevel side), optionally turned by
// 180 deg at turn_at_depth_mm.
#include <array>
#include <optional>
#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/planning/planning_settings.hpp"
#include "prostasim/scenario/guide_actor.hpp"
#include "prostasim/scenario/needle_actor.hpp"

namespace prostasim::planning {

// Variable indices (the order of PlanVariables::values).
enum PlanVariable : int { offset_along = 0, offset_lateral, tilt_along, tilt_lateral, depth, bevel, plan_variable_count };
const char* variable_name(int variable);  // e.g. "offset_along_mm"

struct PlanVariables {
  std::array<double, plan_variable_count> values{};
  std::optional<double> turn_at_depth_mm;
  double& operator[](int i) { return values[i]; }
  double operator[](int i) const { return values[i]; }
};

// The allowed range of each variable.
Range variable_range(const PlanningSettings& settings, int variable);

struct GuideFrame {
  scenario::GuidePlacement placement;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitY();
  Eigen::Vector3d along = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d lateral = Eigen::Vector3d::UnitX();
  double inside_guide_mm = 0.5;
};

// The frame of the scenario's guide placed on the model (place_guide). InputError for a
// scenario without the guide (the planner's entry points are on it) or a needle axis along the
// guide axis.
GuideFrame make_guide_frame(const scenario::ScenarioModel& model, const scenario::ScenarioSettings& settings);

Eigen::Vector3d insertion_direction(const GuideFrame& frame, const PlanVariables& plan);
// Where the tip starts. InputError when the entry lies outside the guide.
Eigen::Vector3d tip_start_mm(const GuideFrame& frame, const PlanVariables& plan);

// The needle actor's settings for the plan (the scenario's needle, moved and turned).
scenario::NeedleActorSettings needle_settings_for_plan(const scenario::ScenarioSettings& settings,
                                                       const GuideFrame& frame, const PlanVariables& plan);

// The straight line to the undeformed target: the entry offsets that put the guide's axis line
// through it when they are in range, else the nearest offset and the tilt that aims at it; the
// depth to it (without the gap to the tissue: the caller subtracts it, plan_insertion does).
PlanVariables straight_line_plan(const GuideFrame& frame, const PlanningSettings& settings,
                                 const Eigen::Vector3d& target_mm, double bevel_deg);

nlohmann::json to_json(const PlanVariables& plan);

}  // namespace prostasim::planning
