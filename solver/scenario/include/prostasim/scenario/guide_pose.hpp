#pragma once
// Where the guide (and the needle through it) is put on a model: from the anatomy, as the
// scenario gives it, or from a user's 3D Slicer markups file (entry point and direction).
//
// Anatomy: the rectal lumen's axis is the principal axis of the lumen surface nodes (the
// largest-variance direction of their positions, oriented superior, +z in RAS); the guide's axis
// point is the point of that axis nearest the prostate centroid (kept far enough below the
// lumen's closed end for the tip), and it travels from there toward the centroid. The needle
// enters from the guide along that travel (needle.aim_at_target: straight at the centroid). A model without a lumen gets the guide on its
// posterior outer boundary below the prostate (said so, with the settings that place it).
// Every pose is printed by resolve_scenario_pose and recorded in the run's summary.json.
#include <optional>
#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/scenario/guide_actor.hpp"
#include "prostasim/scenario/scenario_config.hpp"
#include "prostasim/scenario/scenario_model.hpp"

namespace prostasim::scenario {

// The lumen's principal axis from its surface nodes.
struct LumenAxis {
  Eigen::Vector3d centre_mm = Eigen::Vector3d::Zero();  // mean of the nodes
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // unit, superior half-space
  double along_min_mm = 0.0, along_max_mm = 0.0;  // node extent along the axis from the centre
  // Largest over second-largest standard deviation: ~1 for a blob (the axis is then unreliable).
  double elongation = 1.0;
  int nodes = 0;
};

// nullopt when the node set is missing or has fewer than 4 nodes.
std::optional<LumenAxis> lumen_axis(const ScenarioModel& model, const std::string& node_set);

// Volume-weighted centroid of the organ's tetrahedra; nullopt when the mesh has no such organ.
std::optional<Eigen::Vector3d> organ_centroid_mm(const meshing::TetMesh& mesh, const std::string& organ);

// The pose a run uses, with where it came from.
struct GuidePose {
  GuidePoseSource source = GuidePoseSource::scenario;
  Eigen::Vector3d axis_point_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis_direction = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d travel_direction = Eigen::Vector3d::UnitY();
  std::string contact_node_set = "rectal_lumen";
  std::optional<Eigen::Vector3d> target_mm;  // the needle's aim (anatomy: the prostate centroid)
  std::string description;                   // one line: what the pose was derived from
  nlohmann::json details = nlohmann::json::object();  // lumen nodes, radius, markups file, ...
  nlohmann::json to_json() const;
};

// The guide pose the settings ask for on this model. InputError naming the setting to change
// when the anatomy gives no usable axis or the markups file is unusable.
GuidePose resolve_guide_pose(const ScenarioModel& model, const GuideSettings& settings);

// Resolves the scenario's guide pose on the model once, in place: axis point, direction, travel
// direction and contact node set become the pose's (pose_resolved set, pose_report filled), and
// with needle.aim_at_target a fixed guide's needle without needle.axis is aimed from the guide's
// tip at the target.
// Prints the pose. Idempotent; place_guide and run_simulation call it on their copy too, so a
// caller that reads settings.guide.travel_direction itself should call it first.
void resolve_scenario_pose(const ScenarioModel& model, ScenarioSettings& settings, bool print = true);

}  // namespace prostasim::scenario
