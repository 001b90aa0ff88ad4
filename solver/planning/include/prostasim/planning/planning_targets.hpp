#pragma once
// Targets to plan for: world points (RAS mm) from a CSV (columns target, x_mm, y_mm, z_mm) or a
// 3D Slicer markups file (.mrk.json, LPS or RAS as its coordinateSystem says; every defined
// control point of its point lists is a target, named by its label; a file with a point list
// named "targets", like plan.mrk.json, gives that list only).
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "prostasim/contact/marker_embedding.hpp"
#include "prostasim/scenario/scenario_model.hpp"

namespace prostasim::planning {

struct PlanningTarget {
  std::string name;
  Eigen::Vector3d position_ras_mm = Eigen::Vector3d::Zero();
};

// InputError naming the file: malformed CSV or markups, an unknown coordinate system, a markups
// file without defined points, an empty list, duplicate names.
std::vector<PlanningTarget> read_planning_targets(const std::filesystem::path& path);

// A target as a material point of the tissue. InputError naming the target when it lies outside
// the mesh, in a rigid organ (bone: the needle cannot reach into it and it does not move).
contact::EmbeddedPoint embed_target(const scenario::ScenarioModel& model, const contact::TetLocator& locator,
                                    const PlanningTarget& target, const std::string& source);

}  // namespace prostasim::planning
