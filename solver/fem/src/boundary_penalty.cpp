#include "prostasim/fem/boundary_penalty.hpp"

#include <algorithm>
#include <map>

#include <Eigen/Geometry>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::fem {

const char* to_string(PenaltyDirection direction) {
  switch (direction) {
    case PenaltyDirection::tangential: return "tangential";
    case PenaltyDirection::normal: return "normal";
    case PenaltyDirection::all: return "all";
  }
  return "unknown";
}

PenaltyDirection penalty_direction_from_string(const std::string& text) {
  for (auto d : {PenaltyDirection::tangential, PenaltyDirection::normal, PenaltyDirection::all})
    if (text == to_string(d)) return d;
  throw pipeline::InputError("penalty direction must be tangential, normal or all, got '" + text + "'");
}

std::vector<BoundaryFacet> boundary_facets(const meshing::TetMesh& mesh) {
  static const int faces[4][4] = {{1, 2, 3, 0}, {0, 2, 3, 1}, {0, 1, 3, 2}, {0, 1, 2, 3}};
  std::map<std::array<int, 3>, std::pair<int, BoundaryFacet>> seen;
  for (const auto& tet : mesh.tets)
    for (const auto& f : faces) {
      BoundaryFacet facet{{tet[f[0]], tet[f[1]], tet[f[2]]}, Eigen::Vector3d::Zero()};
      const Eigen::Vector3d& a = mesh.nodes[facet.nodes[0]];
      Eigen::Vector3d n = 0.5 * (mesh.nodes[facet.nodes[1]] - a).cross(mesh.nodes[facet.nodes[2]] - a);
      if (n.dot(mesh.nodes[tet[f[3]]] - a) > 0.0) n = -n;  // away from the opposite vertex
      facet.normal_times_area = n;
      std::array<int, 3> key = facet.nodes;
      std::sort(key.begin(), key.end());
      auto& entry = seen[key];
      entry.first += 1;
      entry.second = facet;
    }
  std::vector<BoundaryFacet> out;
  for (const auto& [key, entry] : seen)
    if (entry.first == 1) out.push_back(entry.second);
  return out;
}

std::vector<NodeSpring> boundary_penalty_springs(const meshing::TetMesh& mesh, const std::vector<int>& nodes,
                                                 double stiffness_per_area_kpa_per_mm,
                                                 PenaltyDirection direction) {
  PROSTASIM_CHECK(stiffness_per_area_kpa_per_mm >= 0.0, pipeline::InputError,
                  "penalty stiffness_per_area_kpa_per_mm must be non-negative");
  std::vector<char> in_set(mesh.nodes.size(), 0);
  for (int n : nodes) {
    PROSTASIM_CHECK(n >= 0 && n < static_cast<int>(mesh.nodes.size()), pipeline::InputError,
                    "penalty node " + std::to_string(n) + " outside the mesh");
    in_set[n] = 1;
  }
  std::map<int, std::pair<double, Eigen::Vector3d>> area_normal;
  for (const auto& facet : boundary_facets(mesh)) {
    if (!in_set[facet.nodes[0]] || !in_set[facet.nodes[1]] || !in_set[facet.nodes[2]]) continue;
    const double area = facet.normal_times_area.norm();
    for (int n : facet.nodes) {
      // Eigen vectors are not zeroed by default construction: insert an explicit zero.
      auto& entry = area_normal.try_emplace(n, 0.0, Eigen::Vector3d::Zero()).first->second;
      entry.first += area / 3.0;
      entry.second += facet.normal_times_area;
    }
  }
  std::vector<NodeSpring> springs;
  for (const auto& [node, entry] : area_normal) {
    const double norm = entry.second.norm();
    const Eigen::Vector3d n = norm > 0.0 ? Eigen::Vector3d(entry.second / norm) : Eigen::Vector3d::Zero();
    Eigen::Matrix3d P = Eigen::Matrix3d::Identity();
    if (direction == PenaltyDirection::tangential) P -= n * n.transpose();
    if (direction == PenaltyDirection::normal) P = n * n.transpose();
    springs.push_back({node, stiffness_per_area_kpa_per_mm * entry.first * P});
  }
  return springs;
}

}  // namespace prostasim::fem
