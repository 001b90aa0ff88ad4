#include "prostasim/fem/dirichlet_boundary.hpp"

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::fem {

DofMap DirichletBoundary::make_dof_map(int node_count) const {
  std::vector<int> nodes = fixed_nodes;
  for (const auto& p : prescribed) nodes.push_back(p.first);
  return DofMap::from_constrained_nodes(node_count, nodes);
}

Eigen::VectorXd DirichletBoundary::prescribed_vector(int node_count, double scale) const {
  Eigen::VectorXd u = Eigen::VectorXd::Zero(3 * node_count);
  for (const auto& [node, value] : prescribed) {
    PROSTASIM_CHECK(node >= 0 && node < node_count, pipeline::InputError,
                    "prescribed node " + std::to_string(node) + " outside the mesh");
    u.segment<3>(3 * node) = scale * value;
  }
  return u;
}

}  // namespace prostasim::fem
