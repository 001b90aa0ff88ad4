#pragma once
// Dirichlet conditions on whole nodes: fixed (zero displacement) or prescribed displacement.
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "prostasim/fem/dof_map.hpp"

namespace prostasim::fem {

struct DirichletBoundary {
  std::vector<int> fixed_nodes;
  std::vector<std::pair<int, Eigen::Vector3d>> prescribed;  // node, displacement in mm

  // Constrains all three DOFs of every fixed or prescribed node.
  DofMap make_dof_map(int node_count) const;
  // Full vector: prescribed displacements times `scale`, zero elsewhere.
  Eigen::VectorXd prescribed_vector(int node_count, double scale = 1.0) const;
};

}  // namespace prostasim::fem
