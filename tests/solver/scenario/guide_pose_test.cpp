// The guide's pose from the anatomy, a scenario or a Slicer markups file, on the lumen box and
// on the same box moved and rotated: the pose (and the whole indentation) moves with the anatomy.
#include <cmath>
#include <filesystem>
#include <functional>
#include <string>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/scenario/guide_pose.hpp"
#include "prostasim/scenario/scenario_simulation.hpp"
#include "prostasim/segmentation/slicer_markups.hpp"

using namespace prostasim;
using namespace prostasim::contact;
using namespace prostasim::scenario;

namespace {

// Lumen along z through (20, 13), radius 6 mm; "prostate" beyond y = 26; the box 40 x 40 x 30.
const ScenarioModel& box_model() {
  static const ScenarioModel model = make_lumen_box_model();
  return model;
}

// The box rotated by 30 degrees about an oblique axis and shifted 80 mm.
const Eigen::Matrix3d& rotation() {
  static const Eigen::Matrix3d r = Eigen::AngleAxisd(30.0 * M_PI / 180.0, Eigen::Vector3d(1.0, 0.5, 0.3).normalized())
                                       .toRotationMatrix();
  return r;
}
const Eigen::Vector3d kShift(60.0, -40.0, 34.64);  // |shift| = 80 mm

Eigen::Vector3d moved(const Eigen::Vector3d& x) { return rotation() * x + kShift; }

const ScenarioModel& moved_model() {
  static const ScenarioModel model = [] {
    ScenarioModel m = box_model();
    for (auto& x : m.mesh.nodes) x = moved(x);
    m.source = "moved lumen box";
    return m;
  }();
  return model;
}

ScenarioSettings anatomy_settings(double travel_mm) {
  ScenarioSettings s;
  s.mode = SimulationMode::condensed;
  s.time_step_s = 0.05;
  s.vtu_every = 0;
  s.guide.pose = GuidePoseSource::anatomy;
  s.guide.radius_mm = 2.5;
  s.guide.length_mm = 30.0;
  s.guide.tip_along_axis_mm = 12.0;
  s.guide.distance_mm = travel_mm;
  s.guide.speed_mm_s = 0.5;
  s.gauss_seidel.tolerance = 1e-9;
  s.gauss_seidel.max_iterations = 5000;
  return s;
}

std::vector<MarkerDefinition> box_markers() {
  return {{1, {20, 22, 15}}, {2, {20, 30, 15}}, {3, {8, 28, 12}}};
}

double value_of(const StepRecord& step, const std::string& key) {
  for (const auto& [name, value] : step.actor_values.at(0))
    if (name == key) return value;
  return std::nan("");
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const pipeline::InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

}  // namespace

TEST(GuidePose, AnatomyFindsTheLumenAxisAndTravelsTowardTheProstate) {
  const auto axis = lumen_axis(box_model(), "rectal_lumen");
  ASSERT_TRUE(axis);
  EXPECT_GT(axis->direction.z(), 0.999);  // the lumen runs along z; oriented superior
  EXPECT_NEAR(axis->centre_mm.x(), 20.0, 0.5);
  EXPECT_NEAR(axis->centre_mm.y(), 13.0, 0.5);
  const auto prostate = organ_centroid_mm(box_model().mesh, "prostate");
  ASSERT_TRUE(prostate);
  // The slab of whole cells y in [26.67, 40] (cells of 40/12 mm; tets by centroid beyond y = 26).
  EXPECT_LT((*prostate - Eigen::Vector3d(20.0, (80.0 / 3.0 + 40.0) / 2.0, 15.0)).norm(), 1e-9);

  const GuidePose pose = resolve_guide_pose(box_model(), anatomy_settings(1.0).guide);
  EXPECT_EQ(pose.source, GuidePoseSource::anatomy);
  EXPECT_NEAR(pose.axis_point_mm.x(), 20.0, 0.5);
  EXPECT_NEAR(pose.axis_point_mm.y(), 13.0, 0.5);
  EXPECT_NEAR(pose.axis_point_mm.z(), prostate->z(), 0.5);  // level with the prostate centroid
  EXPECT_GT(pose.travel_direction.dot(Eigen::Vector3d::UnitY()), 0.999);
  EXPECT_NEAR(pose.travel_direction.dot(pose.axis_direction), 0.0, 1e-12);
  ASSERT_TRUE(pose.target_mm);
  EXPECT_LT((*pose.target_mm - *prostate).norm(), 1e-12);
  EXPECT_NEAR(pose.details["lumen_radius_mm"].get<double>(), 6.0, 1.0);
}

TEST(GuidePose, MovesWithTheAnatomy) {
  const GuidePose a = resolve_guide_pose(box_model(), anatomy_settings(1.0).guide);
  const GuidePose b = resolve_guide_pose(moved_model(), anatomy_settings(1.0).guide);
  // Same anatomy in another place: the pose is the moved pose (to rounding of the eigen solve).
  EXPECT_LT((b.axis_point_mm - moved(a.axis_point_mm)).norm(), 1e-6);
  EXPECT_GT(b.axis_direction.dot(rotation() * a.axis_direction), 1.0 - 1e-9);
  EXPECT_GT(b.travel_direction.dot(rotation() * a.travel_direction), 1.0 - 1e-9);
  // The phantom's fixed pose would have missed the moved lumen by ~80 mm.
  EXPECT_GT((b.axis_point_mm - a.axis_point_mm).norm(), 50.0);
}

TEST(GuidePose, IndentationOfTheMovedBoxIsTheMovedIndentation) {
  const auto here = run_simulation(box_model(), anatomy_settings(1.0), box_markers());
  std::vector<MarkerDefinition> markers = box_markers();
  for (auto& m : markers) m.position_mm = moved(m.position_mm);
  const auto there = run_simulation(moved_model(), anatomy_settings(1.0), markers);
  const double force = value_of(here.steps.back(), "contact_force_mN");
  const double force_moved = value_of(there.steps.back(), "contact_force_mN");
  EXPECT_GT(force, 0.0);
  EXPECT_GT(value_of(there.steps.back(), "active_contacts"), 0.0);
  EXPECT_NEAR(force_moved, force, 1e-6 * force);
  for (std::size_t i = 0; i < markers.size(); ++i) {
    const Eigen::Vector3d d = here.marker_displacement_mm.back()[i];
    const Eigen::Vector3d d_moved = there.marker_displacement_mm.back()[i];
    EXPECT_GT(d.norm(), 1e-3) << "marker " << markers[i].id;
    EXPECT_LT((d_moved - rotation() * d).norm(), 1e-6 + 1e-5 * d.norm()) << "marker " << markers[i].id;
  }
  EXPECT_EQ(there.summary["guide"]["pose"]["source"], "anatomy");
  EXPECT_EQ(there.summary["guide"]["pose"]["axis_point_mm"].size(), 3u);
}

TEST(GuidePose, NoLumenFallsBackToThePosteriorBoundaryAndSaysSo) {
  ScenarioModel model = box_model();
  model.node_sets.sets["rectal_lumen"].clear();
  const GuidePose pose = resolve_guide_pose(model, anatomy_settings(1.0).guide);
  EXPECT_EQ(pose.contact_node_set, "outer_boundary");
  EXPECT_NE(pose.description.find("no rectal lumen"), std::string::npos) << pose.description;
  EXPECT_NE(pose.description.find("guide.axis_point_mm"), std::string::npos) << pose.description;
  EXPECT_EQ(pose.travel_direction, Eigen::Vector3d::UnitY());
}

TEST(GuidePose, ARectalWallWhoseUnlabelledFacesAreItsOuterSurfaceHasNoLumen) {
  // A solid stand-in reaching the body's surface (3D Slicer's overlapping sphere): its faces to
  // the unlabelled region are the outside of the body, here the prostate slab's outer faces as
  // the "lumen". Their axis runs through the slab, so the guide would be buried there: the
  // posterior fallback, saying why, instead of a refusal at placement.
  ScenarioModel model = box_model();
  std::vector<int> cap;
  for (int n : model.node_sets.sets.at("outer_boundary"))
    if (model.mesh.nodes[static_cast<std::size_t>(n)].y() > 27.0) cap.push_back(n);
  ASSERT_GE(cap.size(), 4u);
  model.node_sets.sets["rectal_lumen"] = cap;
  const GuidePose pose = resolve_guide_pose(model, anatomy_settings(1.0).guide);
  EXPECT_EQ(pose.contact_node_set, "outer_boundary");
  EXPECT_EQ(pose.details["fallback"], "posterior outer boundary");
  EXPECT_NE(pose.description.find("enclose no lumen"), std::string::npos) << pose.description;
  EXPECT_NE(pose.description.find("inside the prostate"), std::string::npos) << pose.description;
  // The box's own lumen (a cavity) is still found, and both simulations run from the fallback.
  EXPECT_FALSE(resolve_guide_pose(box_model(), anatomy_settings(1.0).guide).details.contains("fallback"));
  const auto run = run_simulation(model, anatomy_settings(1.0), box_markers());
  EXPECT_GT(value_of(run.steps.back(), "contact_force_mN"), 0.0);
}

TEST(GuidePose, AGuideInsideTheTissueIsRefusedNamingThePose) {
  // Wholly inside the "prostate" slab: no surface point inside it, nothing to press.
  ScenarioSettings s = anatomy_settings(1.0);
  s.guide.pose = GuidePoseSource::scenario;
  s.guide.placement = "as_given";
  s.guide.axis_point_mm = {20.0, 33.0, 5.0};
  s.guide.axis_direction = {0, 0, 1};
  s.guide.radius_mm = 1.0;
  const std::string what = message_of([&] { run_simulation(box_model(), s, box_markers()); });
  EXPECT_NE(what.find("inside the tissue"), std::string::npos) << what;
  EXPECT_NE(what.find("axis point (20.00, 33.00, 5.00)"), std::string::npos) << what;
  EXPECT_NE(what.find("guide.axis_point_mm"), std::string::npos) << what;
}

TEST(GuidePose, MarkupsLineGivesEntryAndDirection) {
  const std::filesystem::path file = std::filesystem::path(::testing::TempDir()) / "guide_entry.mrk.json";
  // Entry inside the lumen, 2 mm in front of its axis (the faceted wall is ~3.7 mm further), toward +y.
  segmentation::write_slicer_markups(file, {segmentation::line_segment("entry", {20.0, 15.0, 15.0}, {20.0, 30.0, 15.0})});
  ScenarioSettings s = anatomy_settings(1.0);
  s.guide.pose = GuidePoseSource::markups;
  s.guide.markups_file = file.string();
  resolve_scenario_pose(box_model(), s, false);
  EXPECT_EQ(s.guide.pose_report["source"], "markups");
  EXPECT_GT(s.guide.travel_direction.dot(Eigen::Vector3d::UnitY()), 1.0 - 1e-9);
  // The guide's front at the entry point: tip centre = entry - radius * travel.
  const GuidePlacement placed = place_guide(box_model(), s.guide);
  const Eigen::Vector3d front = placed.geometry.tip_centre_mm() - placed.shift_mm * s.guide.travel_direction +
                                s.guide.radius_mm * s.guide.travel_direction;
  EXPECT_LT((front - Eigen::Vector3d(20.0, 15.0, 15.0)).norm(), 1e-6);
  EXPECT_GT(placed.shift_mm, 0.5);  // then advanced to the wall
  // A missing markups file is an InputError naming it.
  s.guide.pose_resolved = false;
  s.guide.markups_file = "/nonexistent/entry.mrk.json";
  const std::string what = message_of([&] { resolve_scenario_pose(box_model(), s, false); });
  EXPECT_NE(what.find("/nonexistent/entry.mrk.json"), std::string::npos) << what;
}

TEST(GuidePose, ScenarioFileSaysWhereThePoseComesFrom) {
  auto pose_of = [](const nlohmann::json& j) { return scenario_settings_from_json(j, "s.json").guide.pose; };
  EXPECT_EQ(pose_of(nlohmann::json::object()), GuidePoseSource::anatomy);
  EXPECT_EQ(pose_of({{"guide", {{"radius_mm", 7.0}}}}), GuidePoseSource::anatomy);
  EXPECT_EQ(pose_of({{"guide", {{"axis_point_mm", {0, -23, -12}}}}}), GuidePoseSource::scenario);
  EXPECT_EQ(pose_of({{"guide", {{"pose", "anatomy"}, {"axis_point_mm", {0, -23, -12}}}}}), GuidePoseSource::anatomy);
  EXPECT_EQ(pose_of({{"guide", {{"markups_file", "entry.mrk.json"}}}}), GuidePoseSource::markups);
  EXPECT_THROW(pose_of({{"guide", {{"pose", "markups"}, {"markups_file", 3}}}}), pipeline::InputError);
  EXPECT_THROW(pose_of({{"guide", {{"pose", "scenario"}, {"markups_file", "entry.mrk.json"}}}}), pipeline::InputError);
  EXPECT_THROW(pose_of({{"guide", {{"pose", "phantom"}}}}), pipeline::InputError);
  // The written settings read back to the same pose.
  const ScenarioSettings s = scenario_settings_from_json({{"guide", {{"axis_point_mm", {1, 2, 3}}}}}, "s.json");
  EXPECT_EQ(scenario_settings_from_json(to_json(s), "again.json").guide.pose, GuidePoseSource::scenario);
}

TEST(GuidePose, PhantomAxisNeverOverridesAGivenPose) {
  const std::filesystem::path phantom = std::filesystem::path(::testing::TempDir()) / "pose_phantom.json";
  pipeline::write_json_atomic(phantom, {{"geometry", {{"rectal_axis_point_mm", {0, -23, -12}}, {"rectal_axis_direction", {0, 0, 1}}}}});
  ScenarioSettings s = scenario_settings_from_json(
      {{"guide", {{"placement", "as_given"}, {"axis_point_mm", {5, 6, 7}}, {"axis_direction", {0, 0, 1}}}}}, "s.json");
  apply_phantom_geometry(s, phantom);
  EXPECT_EQ(s.guide.pose, GuidePoseSource::scenario);
  EXPECT_EQ(s.guide.axis_point_mm, Eigen::Vector3d(5, 6, 7));
  // With the anatomy, the phantom's axis is only a reference in the report.
  ScenarioSettings a = anatomy_settings(1.0);
  apply_phantom_geometry(a, phantom);
  resolve_scenario_pose(box_model(), a, false);
  EXPECT_TRUE(a.guide.pose_report.contains("reference_axis"));
  EXPECT_GT(a.guide.pose_report["reference_axis"]["distance_from_used_axis_mm"].get<double>(), 30.0);
}

TEST(GuidePose, NeedleAimsFromTheFixedGuideAtTheTarget) {
  ScenarioSettings s = anatomy_settings(0.0);
  s.needle.enabled = true;
  s.needle.length_mm = 30.0;
  s.needle.bevel_side = {1.0, 0.0, 0.0};
  ScenarioSettings along = s;
  resolve_scenario_pose(box_model(), along, false);
  EXPECT_FALSE(along.needle.axis);  // by default along the guide's travel
  EXPECT_EQ(along.guide.pose_report["needle"]["source"], "the guide's travel direction");
  s.needle.aim_at_target = true;
  resolve_scenario_pose(box_model(), s, false);
  ASSERT_TRUE(s.needle.axis);
  const GuidePlacement placed = place_guide(box_model(), s.guide);
  const Eigen::Vector3d from = placed.geometry.tip_centre_mm();
  const Eigen::Vector3d target = *organ_centroid_mm(box_model().mesh, "prostate");
  EXPECT_GT(s.needle.axis->dot((target - from).normalized()), 1.0 - 1e-12);
  const NeedleActorSettings a = needle_actor_settings(s, &placed, make_guide_trajectory(s));
  // The needle's line passes through the target.
  const Eigen::Vector3d d = target - a.base_mm;
  EXPECT_LT((d - d.dot(a.axis) * a.axis).norm(), 1e-9);
}
