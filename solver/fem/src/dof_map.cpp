#include "prostasim/fem/dof_map.hpp"

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::fem {

DofMap::DofMap(int node_count, const std::vector<int>& constrained_dofs)
    : node_count_(node_count), dof_to_free_(3 * static_cast<std::size_t>(node_count), 0) {
  for (int d : constrained_dofs) {
    PROSTASIM_CHECK(d >= 0 && d < 3 * node_count, pipeline::InputError,
                    "constrained DOF " + std::to_string(d) + " outside 0.." +
                        std::to_string(3 * node_count - 1));
    dof_to_free_[d] = -1;
  }
  for (int d = 0; d < 3 * node_count; ++d) {
    if (dof_to_free_[d] < 0) continue;
    dof_to_free_[d] = static_cast<int>(free_to_dof_.size());
    free_to_dof_.push_back(d);
  }
}

DofMap DofMap::from_constrained_nodes(int node_count, const std::vector<int>& nodes) {
  std::vector<int> dofs;
  dofs.reserve(3 * nodes.size());
  for (int n : nodes) {
    PROSTASIM_CHECK(n >= 0 && n < node_count, pipeline::InputError,
                    "constrained node " + std::to_string(n) + " outside 0.." +
                        std::to_string(node_count - 1));
    for (int i = 0; i < 3; ++i) dofs.push_back(3 * n + i);
  }
  return DofMap(node_count, dofs);
}

Eigen::VectorXd DofMap::restrict_to_free(const Eigen::VectorXd& full) const {
  Eigen::VectorXd free(free_count());
  for (int f = 0; f < free_count(); ++f) free[f] = full[free_to_dof_[f]];
  return free;
}

void DofMap::scatter_free(const Eigen::VectorXd& free, Eigen::VectorXd& full) const {
  for (int f = 0; f < free_count(); ++f) full[free_to_dof_[f]] = free[f];
}

}  // namespace prostasim::fem
