#pragma once
// Reduction to free degrees of freedom: Dirichlet DOFs (fixed or prescribed) are eliminated.
// DOF d = 3 * node + component; free DOFs are numbered consecutively in DOF order.
#include <vector>

#include <Eigen/Core>

namespace prostasim::fem {

class DofMap {
 public:
  DofMap() = default;
  // constrained_dofs: any order, duplicates allowed.
  DofMap(int node_count, const std::vector<int>& constrained_dofs);
  static DofMap from_constrained_nodes(int node_count, const std::vector<int>& nodes);

  int node_count() const { return node_count_; }
  int dof_count() const { return 3 * node_count_; }
  int free_count() const { return static_cast<int>(free_to_dof_.size()); }
  // -1 when the DOF is constrained.
  int free_index(int dof) const { return dof_to_free_[dof]; }
  bool is_free(int dof) const { return dof_to_free_[dof] >= 0; }
  const std::vector<int>& free_dofs() const { return free_to_dof_; }

  Eigen::VectorXd restrict_to_free(const Eigen::VectorXd& full) const;
  // Writes free values into a full vector, leaving constrained entries untouched.
  void scatter_free(const Eigen::VectorXd& free, Eigen::VectorXd& full) const;

 private:
  int node_count_ = 0;
  std::vector<int> dof_to_free_;
  std::vector<int> free_to_dof_;
};

}  // namespace prostasim::fem
