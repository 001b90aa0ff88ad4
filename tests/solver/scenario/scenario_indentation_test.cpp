// The indentation scenario on a small box with a lumen: the must-hold properties.
#include <cmath>
#include <fstream>
#include <iostream>

#include <gtest/gtest.h>

#include "scenario_test_meshes.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/scenario/condensed_tissue.hpp"
#include "prostasim/scenario/scenario_simulation.hpp"

using namespace prostasim;
using namespace prostasim::fem;
using namespace prostasim::contact;
using namespace prostasim::scenario;

namespace {

const ScenarioModel& box_model() {
  static const ScenarioModel model = make_lumen_box_model();
  return model;
}

// Guide along the lumen axis (the faceted lumen: radius 6 mm at (20, 13)), pressing +y toward
// the "prostate".
ScenarioSettings box_settings(double travel_mm, SimulationMode mode) {
  ScenarioSettings s = prostasim::testing::lumen_box_guide_push(travel_mm);
  s.mode = mode;
  s.time_step_s = 0.01;
  s.vtu_every = 0;
  s.guide.surface_subdivision = 2;
  return s;
}

// Near the lumen (in front of the guide), mid-way, far.
std::vector<MarkerDefinition> box_markers() {
  return {{1, {20, 22, 12}}, {2, {20, 30, 12}}, {3, {20, 37, 12}}, {4, {8, 28, 12}}};
}

double max_abs(const Eigen::VectorXd& v) { return v.size() ? v.cwiseAbs().maxCoeff() : 0.0; }

}  // namespace

TEST(IndentationScenario, ZeroTravelMovesNothing) {
  for (auto mode : {SimulationMode::dynamic, SimulationMode::condensed}) {
    auto s = box_settings(0.0, mode);
    s.duration_s = 0.2;
    const auto r = run_simulation(box_model(), s, box_markers());
    EXPECT_EQ(max_abs(r.final_displacement_mm), 0.0) << to_string(mode);
    for (const auto& d : r.marker_displacement_mm.back()) EXPECT_EQ(d.norm(), 0.0);
  }
}

TEST(IndentationScenario, CompressiveContactWithoutPenetrationAndNearestMarkersMoveMost) {
  auto s = box_settings(1.5, SimulationMode::dynamic);
  std::vector<double> min_lambda;
  const auto r = run_simulation(box_model(), s, box_markers());
  ASSERT_EQ(r.steps.size(), 300u);
  for (const auto& step : r.steps) {
    EXPECT_TRUE(step.gauss_seidel.converged) << "step " << step.step << ": " << step.gauss_seidel.message;
    double along = 0, active = 0, penetration = 0;
    for (const auto& [k, v] : step.actor_values[0]) {
      if (k == "contact_force_along_travel_mN") along = v;
      if (k == "active_contacts") active = v;
      if (k == "max_penetration_mm") penetration = v;
    }
    EXPECT_GE(along, 0.0);
    EXPECT_LE(penetration, 1e-3) << "step " << step.step;
    if (step.step > 5) {
      EXPECT_GT(active, 0);
    }
  }
  EXPECT_LE(r.summary["max_penetration_mm"].get<double>(), 1e-3);
  EXPECT_GE(r.summary["guide"]["final_contact_force_mN"].get<double>(), 0.0);
  const auto& d = r.marker_displacement_mm.back();
  EXPECT_GT(d[0].norm(), d[1].norm());
  EXPECT_GT(d[1].norm(), d[2].norm());
  EXPECT_GT(d[0].y(), 0.05);  // pushed along the travel
}

// Corotational implicit Euler against the box lumen (the geometric-nonlinearity effect): the run
// completes with no element inverted, every committed state in equilibrium (Newton converged,
// contact kept), and the corotational answer tends to the linear one as the travel goes to zero
// while differing visibly at 1 mm (strains near the guide are tens of percent there).
TEST(IndentationScenario, CorotationalDynamicCompletesWithoutInversionAndTendsToLinear) {
  auto run = [&](double travel_mm, ElementFormulation formulation) {
    auto s = box_settings(travel_mm, SimulationMode::dynamic);
    s.time_step_s = 0.05;
    s.formulation = formulation;
    return run_simulation(box_model(), s, box_markers());
  };
  const auto corot = run(1.0, ElementFormulation::corotational);
  ASSERT_EQ(corot.steps.size(), 40u);
  for (const auto& step : corot.steps) {
    EXPECT_TRUE(step.tissue.ok()) << step.tissue.message;
    EXPECT_TRUE(step.gauss_seidel.converged) << "step " << step.step;
    for (const auto& [k, v] : step.actor_values[0]) {
      if (k == "contact_force_along_travel_mN") EXPECT_GE(v, 0.0);
      // A step's constraint rounds end once a round moves the contact nodes by at most the
      // tolerance: the penetration left at the committed equilibrium is of that size.
      if (k == "max_penetration_mm") EXPECT_LE(v, ConstraintRoundOptions{}.tolerance_mm) << "step " << step.step;
    }
  }
  EXPECT_GT(corot.tissue_timings.newton_iterations, 40);
  EXPECT_LE(corot.tissue_timings.worst_newton_residual, 1e-9);
  auto body = box_model().make_body();
  const ElementDeformation worst = body->most_compressed_element(corot.final_displacement_mm);
  EXPECT_EQ(worst.inverted_count, 0);
  EXPECT_GT(worst.det_F, 0.2) << describe(worst, box_model().mesh);

  const auto linear = run(1.0, ElementFormulation::linear);
  const Eigen::Vector3d dc = corot.marker_displacement_mm.back()[0], dl = linear.marker_displacement_mm.back()[0];
  EXPECT_GT((dc - dl).norm(), 0.03 * dl.norm());  // geometric nonlinearity is visible at 1 mm
  EXPECT_LT((dc - dl).norm(), 0.5 * dl.norm());

  const auto corot_small = run(0.1, ElementFormulation::corotational);
  const auto linear_small = run(0.1, ElementFormulation::linear);
  for (std::size_t m = 0; m < 2; ++m) {
    const Eigen::Vector3d a = corot_small.marker_displacement_mm.back()[m], b = linear_small.marker_displacement_mm.back()[m];
    EXPECT_GT(b.norm(), 1e-3);
    EXPECT_LT((a - b).norm(), 0.02 * b.norm()) << "marker " << m;
  }
}

// The corotational run through a 2 mm push and a 10 s hold at the diagnosis' forward step (0.1 s):
// every step of the hold converges (Newton and contact), no element inverts, and the held state
// stays put (the markers settle by less than 5 % of their displacement in the hold; 2.7 % measured).
// At 3 mm the box's coarse elements in front of the 2.5 mm guide tip are crushed (det F < 0 at
// equilibrium: linear-in-stretch elements have no volumetric barrier); the run then stops with the
// element named, and the diagnosis reports the candidate unavailable with that reason.
TEST(IndentationScenario, CorotationalRunSurvivesATenSecondHold) {
  auto s = box_settings(2.0, SimulationMode::dynamic);
  s.time_step_s = 0.1;
  s.hold_s = 10.0;
  s.formulation = ElementFormulation::corotational;
  const auto r = run_simulation(box_model(), s, box_markers());
  ASSERT_EQ(r.steps.size(), 140u);
  for (const auto& step : r.steps) {
    ASSERT_TRUE(step.tissue.ok()) << "step " << step.step << ": " << step.tissue.message;
    EXPECT_TRUE(step.gauss_seidel.converged) << "step " << step.step;
  }
  EXPECT_LE(r.tissue_timings.worst_newton_residual, 1e-9);
  auto body = box_model().make_body();
  const ElementDeformation worst = body->most_compressed_element(r.final_displacement_mm);
  EXPECT_EQ(worst.inverted_count, 0) << describe(worst, box_model().mesh);
  const auto& at_push_end = r.marker_displacement_mm[40];  // samples: 0, then each step
  const auto& at_hold_end = r.marker_displacement_mm.back();
  for (std::size_t m = 0; m < at_hold_end.size(); ++m)
    EXPECT_LT((at_hold_end[m] - at_push_end[m]).norm(), 0.05 * at_push_end[m].norm() + 1e-3) << "marker " << m;
}

TEST(IndentationScenario, MultipliersAreNeverNegative) {
  // Directly on the actor: every multiplier of every step.
  const ScenarioModel& model = box_model();
  auto s = box_settings(1.0, SimulationMode::quasi_static);
  const GuidePlacement placement = place_guide(model, s.guide);
  GuideActor guide(placement.geometry, s.guide.travel_direction, make_guide_trajectory(s), placement.surface,
                   s.guide.contact);
  auto body = model.make_body();
  CondensedTissueOptions o;
  o.lazy_responses = true;
  CondensedTissue tissue(*body, model.fixed_nodes, o);
  ScenarioRunner runner(tissue, {&guide}, s.gauss_seidel);
  runner.initialize();
  int active_steps = 0;
  for (int k = 0; k < 200; ++k) {
    runner.step();
    for (double l : guide.normal_multipliers()) EXPECT_GE(l, 0.0);
    active_steps += guide.active_contacts() > 0;
  }
  EXPECT_GT(active_steps, 150);
}

TEST(IndentationScenario, LinearQuasiStaticDisplacementsScaleWithTravel) {
  // Contact makes the response piecewise linear: it is linear while the set of touching points
  // stays the same, which travels far below the spacing of the surface points ensure. What is
  // left is the curvature of the guide (the gap is not linear in the point's motion): ~0.3%.
  auto run = [&](double travel) {
    auto s = box_settings(travel, SimulationMode::condensed);
    return run_simulation(box_model(), s, box_markers());
  };
  const auto a = run(0.01), b = run(0.02);
  auto active = [](const SimulationResult& r) { return r.summary["guide"]["final_active_contacts"].get<int>(); };
  ASSERT_EQ(active(a), active(b));
  for (std::size_t m = 0; m < a.markers.size(); ++m) {
    const Eigen::Vector3d da = a.marker_displacement_mm.back()[m], db = b.marker_displacement_mm.back()[m];
    EXPECT_LT((db - 2.0 * da).norm(), 1e-2 * db.norm()) << "marker " << a.markers[m].marker.id;
  }
}

TEST(IndentationScenario, DynamicAndCondensedAgreeAtHalfMillimetrePerSecond) {
  auto dyn = box_settings(2.0, SimulationMode::dynamic);
  auto con = box_settings(2.0, SimulationMode::condensed);
  const auto d = run_simulation(box_model(), dyn, box_markers());
  const auto c = run_simulation(box_model(), con, box_markers());
  ASSERT_EQ(d.time_s.size(), c.time_s.size());
  double worst = 0.0;
  for (std::size_t k = 0; k < d.time_s.size(); ++k)
    for (std::size_t m = 0; m < d.markers.size(); ++m)
      worst = std::max(worst, (d.marker_displacement_mm[k][m] - c.marker_displacement_mm[k][m]).norm());
  EXPECT_LT(worst, 0.01);
  EXPECT_GT(d.marker_displacement_mm.back()[0].norm(), 0.2);  // the comparison is not of zeros
  // The quasi-static full-field mode is the condensed one with responses on demand.
  auto qs = box_settings(2.0, SimulationMode::quasi_static);
  const auto q = run_simulation(box_model(), qs, box_markers());
  EXPECT_LT((q.final_displacement_mm - c.final_displacement_mm).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(IndentationScenario, FrictionStaysCompressiveAndAnUnconvergedResolutionIsReported) {
  // Coulomb friction on this jagged lumen does not reach 1e-6 mm with projected Gauss-Seidel in
  // every step (a known limit, see docs/indentation.md): it must then be reported, never silent.
  auto s = box_settings(1.0, SimulationMode::dynamic);
  s.guide.contact.friction_coefficient = 0.3;
  s.gauss_seidel.tolerance = 1e-6;
  s.gauss_seidel.max_iterations = 500;
  const auto r = run_simulation(box_model(), s, box_markers());
  for (const auto& step : r.steps)
    for (const auto& [k, v] : step.actor_values[0])
      if (k == "contact_force_along_travel_mN") EXPECT_GE(v, 0.0);
  int unconverged = 0;
  for (const auto& step : r.steps) unconverged += !step.gauss_seidel.converged;
  EXPECT_EQ(unconverged, r.run.unconverged_steps);
  EXPECT_EQ(r.summary["gauss_seidel"]["unconverged_steps"].get<int>(), unconverged);
  if (unconverged > 0) {
    ASSERT_FALSE(r.summary["warnings"].empty());
    EXPECT_NE(r.summary["warnings"].dump().find("Gauss-Seidel did not reach"), std::string::npos);
  }
  EXPECT_GT(r.marker_displacement_mm.back()[0].norm(), 0.01);
}

TEST(IndentationScenario, BadInputIsNamed) {
  // A guide placed as given across the lumen wall starts inside the tissue.
  auto s = box_settings(1.0, SimulationMode::condensed);
  s.guide.placement = "as_given";
  s.guide.axis_point_mm = {20.0, 17.0, 0.0};
  try {
    run_simulation(box_model(), s, box_markers());
    FAIL() << "guide inside tissue accepted";
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("inside the tissue"), std::string::npos) << e.what();
  }
  // Marker outside the mesh.
  auto markers = box_markers();
  markers.push_back({9, {20, 60, 12}});
  try {
    run_simulation(box_model(), box_settings(1.0, SimulationMode::condensed), markers);
    FAIL() << "marker outside accepted";
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("marker 9"), std::string::npos) << e.what();
  }
  // Non-monotonic trajectory file.
  const std::string path = ::testing::TempDir() + "/bad_trajectory.csv";
  std::ofstream(path) << "time_s,displacement_mm\n0,0\n1,0.5\n1,0.7\n";
  auto f = box_settings(1.0, SimulationMode::condensed);
  f.guide.trajectory_file = path;
  EXPECT_THROW(run_simulation(box_model(), f, box_markers()), pipeline::InputError);
}

TEST(ScenarioSettings, UnknownKeysAndBadValuesAreInputErrors) {
  EXPECT_THROW(scenario_settings_from_json(nlohmann::json{{"time_step", 0.01}}, "s.json"), pipeline::InputError);
  EXPECT_THROW(scenario_settings_from_json(nlohmann::json{{"guide", {{"radius", 3}}}}, "s.json"), pipeline::InputError);
  EXPECT_THROW(scenario_settings_from_json(nlohmann::json{{"time_step_s", -1}}, "s.json"), pipeline::InputError);
  EXPECT_THROW(scenario_settings_from_json(nlohmann::json{{"constraint_rounds", {{"acceleration", "anderson"}}}}, "s.json"),
               pipeline::InputError);
  EXPECT_THROW(scenario_settings_from_json(nlohmann::json{{"constraint_rounds", {{"max_rounds", 0}}}}, "s.json"),
               pipeline::InputError);
  EXPECT_THROW(scenario_settings_from_json(nlohmann::json{{"constraint_rounds", {{"rounds", 2}}}}, "s.json"),
               pipeline::InputError);
  const auto rounds = scenario_settings_from_json(
      nlohmann::json{{"constraint_rounds", {{"acceleration", "none"}, {"max_rounds", 5}, {"tolerance_mm", 0.001}}}}, "s.json");
  EXPECT_EQ(rounds.constraint_rounds.acceleration, RoundAcceleration::none);
  EXPECT_EQ(rounds.constraint_rounds.max_rounds, 5);
  EXPECT_EQ(scenario_settings_from_json(to_json(rounds), "again").constraint_rounds.tolerance_mm, 0.001);
  EXPECT_THROW(scenario_settings_from_json(nlohmann::json{{"guide", {{"contact", {{"surface_shape", "smooth"}}}}}}, "s.json"),
               pipeline::InputError);
  // Curved is the default; a scenario that asks for facets gets them, also through to_json.
  const auto facets =
      scenario_settings_from_json(nlohmann::json{{"guide", {{"contact", {{"surface_shape", "facets"}}}}}}, "s.json");
  EXPECT_EQ(facets.guide.surface_shape, contact::SurfaceShape::facets);
  EXPECT_EQ(scenario_settings_from_json(to_json(facets), "again").guide.surface_shape, contact::SurfaceShape::facets);
  EXPECT_EQ(scenario_settings_from_json(nlohmann::json::object(), "s.json").guide.surface_shape,
            contact::SurfaceShape::curved);
  EXPECT_EQ(GuideSettings{}.surface_shape, contact::SurfaceShape::curved);
  const auto s = scenario_settings_from_json(
      nlohmann::json{{"mode", "condensed"}, {"guide", {{"trajectory", {{"distance_mm", 3}}}}}}, "s.json");
  EXPECT_EQ(s.mode, SimulationMode::condensed);
  EXPECT_EQ(s.guide.distance_mm, 3.0);
  // Round trip through to_json.
  const auto again = scenario_settings_from_json(to_json(s), "again");
  EXPECT_EQ(again.guide.distance_mm, 3.0);
  EXPECT_EQ(again.mode, SimulationMode::condensed);
}

// Neo-Hookean implicit Euler pushed against the box lumen: each step repeats the constraint
// round about the equilibrium with the previous round's forces, and the rounds contract (the
// last round of every step moves the contact nodes by far less than the guide's 0.25 mm step;
// on the box the contraction is slow where the guide tip crushes the coarse elements, so not
// every step reaches the 0.004 mm tolerance within the rounds). Linear tissue runs one round a
// step: its correction is exact, and its outputs are those of the single-round scheme.
TEST(IndentationScenario, NeoHookeanStepsRepeatTheContactRoundLinearOnesDoNot) {
  auto run = [&](ElementFormulation formulation) {
    auto s = box_settings(2.0, SimulationMode::dynamic);
    s.time_step_s = 0.5;
    s.formulation = formulation;
    return run_simulation(box_model(), s, box_markers());
  };
  const auto nh = run(ElementFormulation::neo_hookean);
  ASSERT_EQ(nh.steps.size(), 8u);
  EXPECT_GT(nh.run.max_constraint_rounds, 1);
  EXPECT_LE(nh.run.max_constraint_rounds, ConstraintRoundOptions{}.max_rounds);
  EXPECT_GT(nh.run.constraint_rounds, nh.run.steps);
  EXPECT_EQ(nh.tissue_timings.extra_constraint_rounds, nh.run.constraint_rounds - nh.run.steps);
  EXPECT_LT(nh.run.worst_round_change_mm, 0.1);  // of a 0.25 mm guide step
  for (const auto& step : nh.steps) {
    EXPECT_TRUE(step.gauss_seidel.converged) << "step " << step.step;
    if (step.constraint_rounds < ConstraintRoundOptions{}.max_rounds)
      EXPECT_LE(step.round_change_mm, ConstraintRoundOptions{}.tolerance_mm) << "step " << step.step;
  }

  const auto linear = run(ElementFormulation::linear);
  EXPECT_EQ(linear.run.constraint_rounds, linear.run.steps);
  EXPECT_EQ(linear.run.max_constraint_rounds, 1);
  EXPECT_EQ(linear.tissue_timings.extra_constraint_rounds, 0);
}

// The further rounds are a fixed-point iteration f <- G(f) on the step's contact forces (with
// the guide's distance linearised about the previous round's equilibrium). Run to a tight
// tolerance, plain rounds and Aitken-relaxed ones must reach the same equilibrium (the fixed
// point does not depend on how it is approached), Aitken's in fewer rounds; and with the default
// rounds Aitken's must end nearer that equilibrium than the plain rounds' (within 1 % of the
// force; measured 0.24 mN of 62 against 1.25).
TEST(IndentationScenario, AitkenRoundsReachTheSameContactEquilibriumInFewerRounds) {
  auto run = [&](RoundAcceleration acceleration, int max_rounds, double tolerance_mm) {
    auto s = box_settings(2.0, SimulationMode::dynamic);
    s.time_step_s = 0.5;
    s.formulation = ElementFormulation::neo_hookean;
    s.constraint_rounds.acceleration = acceleration;
    s.constraint_rounds.max_rounds = max_rounds;
    s.constraint_rounds.tolerance_mm = tolerance_mm;
    return run_simulation(box_model(), s, box_markers());
  };
  auto forces = [](const SimulationResult& r) {
    std::vector<double> f;
    for (const auto& step : r.steps)
      for (const auto& [k, v] : step.actor_values[0])
        if (k == "contact_force_along_travel_mN") f.push_back(v);
    return f;
  };
  EXPECT_EQ(ConstraintRoundOptions{}.acceleration, RoundAcceleration::aitken);
  const auto plain = run(RoundAcceleration::none, 20, 1e-4);
  const auto aitken = run(RoundAcceleration::aitken, 20, 1e-4);
  const ConstraintRoundOptions defaults;
  const auto plain3 = run(RoundAcceleration::none, defaults.max_rounds, defaults.tolerance_mm);
  const auto aitken3 = run(RoundAcceleration::aitken, defaults.max_rounds, defaults.tolerance_mm);
  const auto fp = forces(plain), fa = forces(aitken), fp3 = forces(plain3), fa3 = forces(aitken3);
  ASSERT_EQ(fp.size(), 8u);
  ASSERT_EQ(fa.size(), 8u);
  double gap = 0, miss_plain3 = 0, miss_aitken3 = 0, largest = 0;
  for (std::size_t i = 0; i < fp.size(); ++i) {
    gap = std::max(gap, std::abs(fp[i] - fa[i]));
    miss_plain3 = std::max(miss_plain3, std::abs(fp3[i] - fp[i]));
    miss_aitken3 = std::max(miss_aitken3, std::abs(fa3[i] - fp[i]));
    largest = std::max(largest, std::abs(fp[i]));
  }
  std::cout << "rounds plain " << plain.run.constraint_rounds << " (limited " << plain.run.round_limited_steps
            << "), aitken " << aitken.run.constraint_rounds << " (limited " << aitken.run.round_limited_steps
            << "); force gap " << gap << " mN of " << largest << "; default rounds: plain misses " << miss_plain3
            << " mN, aitken " << miss_aitken3 << " mN\n";
  EXPECT_EQ(plain.run.round_limited_steps, 0);
  EXPECT_EQ(aitken.run.round_limited_steps, 0);
  EXPECT_LT(gap, 1e-3 * largest);
  EXPECT_LT(aitken.run.constraint_rounds, plain.run.constraint_rounds);
  EXPECT_LT(miss_aitken3, miss_plain3);
  EXPECT_LT(miss_aitken3, 0.01 * largest);
}
