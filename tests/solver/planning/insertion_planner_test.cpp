// The planner on a small lumen box (40 x 40 x 30 mm, prostate beyond y = 26 mm, bone face fixed):
// the guide in the lumen, the needle inserted along +y. Truths: a straight insertion of a
// symmetric needle in tissue at rest hits its straight-line target (zero iterations); a target
// moved in the guide plane is reached by the same entry offset to first order; bad targets.
#include <gtest/gtest.h>

#include <cmath>

#include <nlohmann/json.hpp>

#include "prostasim/pipeline/errors.hpp"
#include "prostasim/planning/insertion_planner.hpp"
#include "prostasim/planning/plan_execution.hpp"
#include "prostasim/planning/plan_output.hpp"
#include "prostasim/planning/planning_settings.hpp"
#include "prostasim/planning/planning_targets.hpp"
#include "prostasim/scenario/scenario_model.hpp"

namespace prostasim::planning {
namespace {

// The lumen is along z at (20, 13), radius 6; the guide (radius 2.5) lies in it, pushed against
// the anterior wall (+y); the needle leaves it at z = 15 mm.
nlohmann::json box_scenario(double kappa_per_mm, double diameter_mm, double tolerance_mm) {
  return {{"scenario", "insertion"},
          {"time_step_s", 1.0},
          {"mode", "condensed"},
          {"output", {{"vtu_every", 0}}},
          {"guide",
           {{"radius_mm", 2.5},
            {"length_mm", 30.0},
            {"axis_point_mm", {20.0, 13.0, 0.0}},
            {"axis_direction", {0.0, 0.0, 1.0}},
            {"tip_along_axis_mm", 17.5},
            {"placement", "touch"},
            {"initial_gap_mm", 0.0},
            {"travel_direction", {0.0, 1.0, 0.0}},
            {"trajectory", {{"distance_mm", 0.0}, {"speed_mm_s", 0.5}, {"start_time_s", 0.0}}}}},
          {"needle",
           {{"diameter_mm", diameter_mm},
            {"length_mm", 60.0},
            {"kappa_bevel_per_mm", kappa_per_mm},
            {"bevel_side", {0.0, 0.0, 1.0}},
            {"depth_mm", 10.0},
            {"tube_radius_mm", 6.0}}},
          {"planning",
           {{"offset_along_mm", {-6.0, 2.0}},
            {"offset_lateral_mm", {-1.5, 1.5}},
            {"depth_mm", {1.0, 40.0}},
            {"tolerance_mm", tolerance_mm},
            {"accept_mm", 0.5}}}};
}

struct BoxCase {
  scenario::ScenarioModel model = scenario::make_lumen_box_model();
  PlanningScenario scenario;
  std::unique_ptr<PlanningForward> forward;
  BoxCase(double kappa, double diameter, double tolerance)
      : scenario(planning_scenario_from_json(box_scenario(kappa, diameter, tolerance), "box scenario")) {
    model.source = "lumen box";
    forward = std::make_unique<PlanningForward>(model, scenario);
  }
};

TEST(InsertionPlanner, StraightLineHitReturnsUnchangedWithZeroIterations) {
  BoxCase c(0.0, 1.0, 0.02);  // symmetric tip, no friction: the tissue stays at rest
  for (const Eigen::Vector3d target : {Eigen::Vector3d(20.0, 31.0, 14.0), Eigen::Vector3d(21.0, 30.0, 12.0),
                                       Eigen::Vector3d(25.0, 30.0, 15.0)}) {  // the last needs a lateral tilt
    const PlanResult r = plan_insertion(*c.forward, {"t", target});
    EXPECT_EQ(r.iterations, 0) << target.transpose();
    EXPECT_EQ(r.forward_runs, 1);
    EXPECT_TRUE(r.reached);
    EXPECT_LT(r.miss_mm(), 0.02) << target.transpose();
    EXPECT_LT(r.outcome.target_displacement_mm.norm(), 1e-6);
    for (int v = 0; v < plan_variable_count; ++v) EXPECT_EQ(r.plan[v], r.straight[v]) << variable_name(v);
  }
  const PlanResult tilted = plan_insertion(*c.forward, {"t", {25.0, 30.0, 15.0}});
  EXPECT_EQ(tilted.plan[offset_lateral], 1.5);  // held at its bound, the tilt aims from there
  const Eigen::Vector3d start = tilted.outcome.tip_start_mm;
  EXPECT_NEAR(std::tan(tilted.plan[tilt_lateral] * M_PI / 180.0), (25.0 - start.x()) / (30.0 - start.y()), 1e-9);
}

TEST(InsertionPlanner, TargetMovedInTheGuidePlaneIsReachedByTheSameOffset) {
  BoxCase c(0.03, 0.5, 0.005);  // a thin bevel-tip needle: the straight line misses
  const Eigen::Vector3d target(20.5, 31.0, 13.0);
  const PlanResult base = plan_insertion(*c.forward, {"base", target});
  ASSERT_TRUE(base.reached);
  EXPECT_GT(base.straight_miss_mm(), 0.02) << "the bevel must bend the straight-line insertion off its target";
  EXPECT_GE(base.iterations, 1);
  EXPECT_LT(base.miss_mm(), 0.005);
  const double delta = 1.0;  // mm, along the guide and laterally
  const PlanResult along = plan_insertion(*c.forward, {"along", target + delta * c.forward->frame().along});
  const PlanResult lateral = plan_insertion(*c.forward, {"lateral", target + delta * c.forward->frame().lateral});
  for (const PlanResult* r : {&along, &lateral}) {
    ASSERT_TRUE(r->reached);
    EXPECT_LT(r->miss_mm(), 0.005);
  }
  // First order: the same offset, the other variables nearly unchanged (the bevel's deflection
  // changes only with the path through slightly different tissue).
  EXPECT_NEAR(along.plan[offset_along] - base.plan[offset_along], delta, 0.05);
  EXPECT_NEAR(along.plan[offset_lateral] - base.plan[offset_lateral], 0.0, 0.05);
  EXPECT_NEAR(lateral.plan[offset_lateral] - base.plan[offset_lateral], delta, 0.05);
  EXPECT_NEAR(lateral.plan[offset_along] - base.plan[offset_along], 0.0, 0.05);
  // Where the insertion ends along the axis (tip start on the round guide + gap to the faceted
  // lumen wall + depth) is unchanged: the depth takes up the changes of the start and the gap.
  auto reach = [](const PlanResult& r) { return r.outcome.tip_start_mm.y() + r.outcome.gap_mm + r.plan[depth]; };
  EXPECT_NEAR(reach(along), reach(base), 0.05);
  EXPECT_NEAR(reach(lateral), reach(base), 0.05);
}

TEST(InsertionPlanner, TargetOutOfRangeIsUnreachableWithItsBindingConstraint) {
  BoxCase c(0.0, 1.0, 0.02);
  nlohmann::json j = box_scenario(0.0, 1.0, 0.02);
  j["planning"]["depth_mm"] = {1.0, 5.0};  // too shallow for a target 12 mm in
  PlanningScenario s = planning_scenario_from_json(j, "short needle");
  PlanningForward forward(c.model, s);
  const PlanResult r = plan_insertion(forward, {"deep", {20.0, 33.0, 14.0}});
  EXPECT_FALSE(r.reached);
  EXPECT_EQ(r.status, "unreachable");
  ASSERT_FALSE(r.binding.empty());
  EXPECT_NE(r.binding.front().find("depth_mm at its upper bound 5"), std::string::npos) << r.binding.front();
  // The closest reachable point: the tip at full depth on the line to the target.
  EXPECT_GT(r.miss_mm(), 5.0);
  EXPECT_EQ(to_json(r)["closest_reachable_point_mm"].size(), 3u);

  // A needle too short for the travel: the depth stops where its base would reach the tissue.
  j = box_scenario(0.0, 1.0, 0.02);
  j["needle"]["length_mm"] = 14.0;
  j["planning"]["depth_mm"] = {1.0, 13.0};
  PlanningForward short_needle(c.model, planning_scenario_from_json(j, "short needle"));
  const PlanResult q = plan_insertion(short_needle, {"deep", {20.0, 33.0, 14.0}});
  EXPECT_FALSE(q.reached);
  ASSERT_FALSE(q.binding.empty());
  EXPECT_NE(q.binding.front().find("depth_mm at the needle length"), std::string::npos) << q.binding.front();
  EXPECT_NEAR(q.outcome.gap_mm + q.plan[depth], 14.0, 1e-5);
}

TEST(InsertionPlanner, PathThroughAnAvoidedOrganIsUnreachableNamingTheOrgan) {
  BoxCase c(0.0, 1.0, 0.02);
  // A "urethra" across the straight path to (20, 31, 14): the adipose tetrahedra around y = 23.
  scenario::ScenarioModel model = c.model;
  model.mesh.organ_names[4] = "urethra";
  model.materials[4] = model.materials.begin()->second;
  for (std::size_t t = 0; t < model.mesh.tets.size(); ++t) {
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (int n : model.mesh.tets[t]) centroid += model.mesh.nodes[n] / 4.0;
    if (std::abs(centroid.y() - 23.0) < 1.5 && std::abs(centroid.x() - 20.0) < 5.0 && std::abs(centroid.z() - 14.0) < 5.0)
      model.mesh.tet_organ[t] = 4;
  }
  nlohmann::json j = box_scenario(0.0, 1.0, 0.02);
  j["planning"]["avoid"] = {{{"organ", "urethra"}, {"margin_mm", 1.0}}, {{"organ", "bladder"}, {"margin_mm", 1.0}}};
  j["planning"]["max_iterations"] = 3;
  PlanningForward forward(model, planning_scenario_from_json(j, "avoid"));
  EXPECT_EQ(forward.missing_avoided_organs(), std::vector<std::string>{"bladder"});
  const PlanResult r = plan_insertion(forward, {"behind", {20.0, 31.0, 14.0}});
  ASSERT_EQ(r.straight_outcome.clearances.size(), 1u);
  EXPECT_LT(r.straight_outcome.clearances[0].clearance_mm, 0.0) << "the straight path crosses the urethra";
  EXPECT_FALSE(r.reached);
  bool named = false;
  for (const auto& b : r.binding) named = named || b.find("avoid urethra") != std::string::npos;
  EXPECT_TRUE(named) << (r.binding.empty() ? "no binding constraint" : r.binding.front());
}

TEST(InsertionPlanner, WrittenPlanExecutedOnTheSameModelReproducesItsPrediction) {
  BoxCase c(0.03, 0.5, 0.005);
  const PlanResult r = plan_insertion(*c.forward, {"t", {20.5, 31.0, 13.0}});
  const std::filesystem::path out =
      std::filesystem::temp_directory_path() / ("planning_execute_test_" + std::to_string(::getpid()));
  write_plan_outputs(out, *c.forward, {r}, {{"format", "prostasim-plan"}}, {0, false});
  const std::vector<PlannedInsertion> plans = read_plan_file(out / "plan.json");
  ASSERT_EQ(plans.size(), 1u);
  for (int v = 0; v < plan_variable_count; ++v) EXPECT_EQ(plans[0].plan[v], r.plan[v]) << variable_name(v);
  const std::vector<PlanExecution> e = execute_plans(*c.forward, plans);
  // Same model, same plan: the same tip and deformed target (the run is deterministic; the
  // tissue reset keeps no state but its cached responses).
  EXPECT_LT((e[0].outcome.tip_mm - r.outcome.tip_mm).norm(), 1e-9);
  EXPECT_NEAR(e[0].error_mm(), r.miss_mm(), 1e-9);
  std::filesystem::remove_all(out);
}

TEST(InsertionPlanner, BadTargetsAndSettingsAreInputErrors) {
  BoxCase c(0.0, 1.0, 0.02);
  // Outside the mesh.
  EXPECT_THROW(embed_target(c.model, c.forward->locator(), {"far", {20.0, 80.0, 15.0}}, "t.csv"), pipeline::InputError);
  // In a rigid organ: a copy of the box with the tetrahedra beyond y = 36 made bone.
  scenario::ScenarioModel rigid = c.model;
  rigid.mesh.organ_names[3] = "pubic_bone";
  rigid.rigid_organs.push_back(3);
  for (std::size_t t = 0; t < rigid.mesh.tets.size(); ++t) {
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (int n : rigid.mesh.tets[t]) centroid += rigid.mesh.nodes[n] / 4.0;
    if (centroid.y() > 36.0) rigid.mesh.tet_organ[t] = 3;
  }
  const contact::TetLocator locator(rigid.mesh);
  try {
    embed_target(rigid, locator, {"bone", {20.0, 39.0, 15.0}}, "t.csv");
    ADD_FAILURE() << "no error for a target in bone";
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("rigid organ \"pubic_bone\""), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(embed_target(rigid, locator, {"soft", {20.0, 30.0, 15.0}}, "t.csv"));
  // Unknown planning key, empty range, a scenario without a needle.
  nlohmann::json j = box_scenario(0.0, 1.0, 0.02);
  j["planning"]["offset_sideways_mm"] = {0, 1};
  EXPECT_THROW(planning_scenario_from_json(j, "s"), pipeline::InputError);
  j = box_scenario(0.0, 1.0, 0.02);
  j["planning"]["depth_mm"] = {10.0, 5.0};
  EXPECT_THROW(planning_scenario_from_json(j, "s"), pipeline::InputError);
  j = box_scenario(0.0, 1.0, 0.02);
  j.erase("needle");
  EXPECT_THROW(planning_scenario_from_json(j, "s"), pipeline::InputError);
}

}  // namespace
}  // namespace prostasim::planning
