#pragma once
// The reference static problem of the study's set-up (used by the CalculiX peer check and the
// benchmarks): the model's fixed nodes, and a patch of a node set (the rectal lumen) pushed by a
// prescribed displacement towards a target organ.
#include <string>

#include "prostasim/fem/dirichlet_boundary.hpp"
#include "prostasim/fem/model.hpp"

namespace prostasim::fem {

struct PatchPush {
  DirichletBoundary boundary;
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();  // unit
  Eigen::Vector3d patch_centre_mm = Eigen::Vector3d::Zero();
  int patch_nodes = 0;
};

// Patch: the nodes of `node_set` within radius_mm of the set's node closest to the centroid of
// `target_organ`; each is displaced push_mm along the unit vector from the patch centre to that
// centroid. Fixed nodes keep zero displacement (a node both fixed and in the patch stays fixed).
// Throws InputError when the set or organ is missing or the patch is empty.
PatchPush make_patch_push(const LoadedModel& model, const std::string& node_set,
                          const std::string& target_organ, double radius_mm, double push_mm);

}  // namespace prostasim::fem
