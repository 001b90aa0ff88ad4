#include "prostasim/fem/patch_push.hpp"

#include <algorithm>
#include <limits>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::fem {

PatchPush make_patch_push(const LoadedModel& loaded, const std::string& node_set,
                          const std::string& target_organ, double radius_mm, double push_mm) {
  const auto set = loaded.node_sets.sets.find(node_set);
  PROSTASIM_CHECK(set != loaded.node_sets.sets.end() && !set->second.empty(), pipeline::InputError,
                  "node set '" + node_set + "' is missing or empty");
  const OrganModel* organ = loaded.model.find_organ(target_organ);
  PROSTASIM_CHECK(organ != nullptr, pipeline::InputError, "organ '" + target_organ + "' is not in the model");
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  int count = 0;
  for (std::size_t t = 0; t < loaded.mesh.tets.size(); ++t)
    if (loaded.mesh.tet_organ[t] == organ->id)
      for (int n : loaded.mesh.tets[t]) target += loaded.mesh.nodes[n], ++count;
  PROSTASIM_CHECK(count > 0, pipeline::InputError, "organ '" + target_organ + "' has no tetrahedra");
  target /= count;
  int closest = -1;
  double best = std::numeric_limits<double>::infinity();
  for (int n : set->second) {
    const double d = (loaded.mesh.nodes[n] - target).norm();
    if (d < best) best = d, closest = n;
  }
  PatchPush push;
  push.boundary.fixed_nodes = loaded.fixed_nodes;
  std::vector<int> patch;
  for (int n : set->second)
    if ((loaded.mesh.nodes[n] - loaded.mesh.nodes[closest]).norm() <= radius_mm &&
        !std::binary_search(loaded.fixed_nodes.begin(), loaded.fixed_nodes.end(), n))
      patch.push_back(n);
  PROSTASIM_CHECK(!patch.empty(), pipeline::InputError, "the push patch on '" + node_set + "' is empty");
  for (int n : patch) push.patch_centre_mm += loaded.mesh.nodes[n];
  push.patch_centre_mm /= static_cast<double>(patch.size());
  push.direction = (target - push.patch_centre_mm).normalized();
  for (int n : patch) push.boundary.prescribed.emplace_back(n, push_mm * push.direction);
  push.patch_nodes = static_cast<int>(patch.size());
  return push;
}

}  // namespace prostasim::fem
