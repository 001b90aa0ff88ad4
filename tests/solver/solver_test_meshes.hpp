#pragma once
// Test-only helpers: box meshes, their boundary nodes, simple material maps.
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "prostasim/solver/box_mesh.hpp"
#include "prostasim/solver/material.hpp"
#include "prostasim/solver/scenario_model.hpp"

namespace prostasim::test {

inline std::vector<int> nodes_where(const TetMesh& mesh, const std::function<bool(const Eigen::Vector3d&)>& keep) {
  std::vector<int> nodes;
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n)
    if (keep(mesh.nodes[n])) nodes.push_back(static_cast<int>(n));
  return nodes;
}

// Nodes on the faces of the axis-aligned box [lo, hi].
inline std::vector<int> box_boundary_nodes(const TetMesh& mesh, const Eigen::Vector3d& lo,
                                           const Eigen::Vector3d& hi, double eps = 1e-9) {
  return nodes_where(mesh, [&](const Eigen::Vector3d& x) {
    for (int a = 0; a < 3; ++a)
      if (std::abs(x[a] - lo[a]) < eps || std::abs(x[a] - hi[a]) < eps) return true;
    return false;
  });
}

inline Material make_material(double young_kpa, double poisson, double density_kg_m3 = 1000.0) {
  Material m;
  m.young_modulus_kpa = young_kpa;
  m.poisson_ratio = poisson;
  m.density_kg_m3 = density_kg_m3;
  return m;
}

inline std::map<int, Material> single_material(int organ, double young_kpa, double poisson,
                                               double density_kg_m3 = 1000.0) {
  return {{organ, make_material(young_kpa, poisson, density_kg_m3)}};
}

// The needle tests' block: x, y in [-half_width, half_width], z in [0, depth] (mm), one soft
// organ (id 1, E = 30 kPa, nu = 0.45), clamped on its four sides and the far face z = depth; the
// needle enters the free face z = 0.
inline ScenarioModel clamped_needle_block(double half_width_mm, double depth_mm, int n_xy, int n_z,
                                          const std::string& source) {
  ScenarioModel m;
  BoxMeshOptions o;
  o.origin_mm = {-half_width_mm, -half_width_mm, 0.0};
  o.size_mm = {2.0 * half_width_mm, 2.0 * half_width_mm, depth_mm};
  o.nx = n_xy;
  o.ny = n_xy;
  o.nz = n_z;
  m.mesh = make_box_tet_mesh(o);
  m.materials[1] = make_material(30.0, 0.45);
  for (int n = 0; n < static_cast<int>(m.mesh.nodes.size()); ++n) {
    const Eigen::Vector3d& x = m.mesh.nodes[n];
    if (std::abs(std::abs(x.x()) - half_width_mm) < 1e-9 || std::abs(std::abs(x.y()) - half_width_mm) < 1e-9 ||
        std::abs(x.z() - depth_mm) < 1e-9)
      m.fixed_nodes.push_back(n);
  }
  m.source = source;
  return m;
}

}  // namespace prostasim::test
