#pragma once
// Test-only helpers for the FEM core: box-mesh node selections and simple material maps.
#include <cmath>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "prostasim/fem/dirichlet_boundary.hpp"
#include "prostasim/fem/material.hpp"
#include "prostasim/meshing/box_mesh.hpp"

namespace prostasim::testing {

inline std::vector<int> nodes_where(const meshing::TetMesh& mesh, const std::function<bool(const Eigen::Vector3d&)>& keep) {
  std::vector<int> nodes;
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n)
    if (keep(mesh.nodes[n])) nodes.push_back(static_cast<int>(n));
  return nodes;
}

// Nodes on the faces of the axis-aligned box [lo, hi].
inline std::vector<int> box_boundary_nodes(const meshing::TetMesh& mesh, const Eigen::Vector3d& lo,
                                           const Eigen::Vector3d& hi, double eps = 1e-9) {
  return nodes_where(mesh, [&](const Eigen::Vector3d& x) {
    for (int a = 0; a < 3; ++a)
      if (std::abs(x[a] - lo[a]) < eps || std::abs(x[a] - hi[a]) < eps) return true;
    return false;
  });
}

inline fem::Material make_material(double young_kpa, double poisson, double density_kg_m3 = 1000.0) {
  fem::Material m;
  m.young_modulus_kpa = young_kpa;
  m.poisson_ratio = poisson;
  m.density_kg_m3 = density_kg_m3;
  return m;
}

inline std::map<int, fem::Material> single_material(int organ, double young_kpa, double poisson,
                                               double density_kg_m3 = 1000.0) {
  return {{organ, make_material(young_kpa, poisson, density_kg_m3)}};
}

// A cube of cells x cells x cells jittered hexahedra split into tetrahedra (seeded).
inline meshing::TetMesh jittered_cube_mesh(std::uint64_t seed, int cells = 4, double size_mm = 20.0) {
  meshing::BoxMeshOptions o;
  o.nx = o.ny = o.nz = cells;
  o.size_mm = Eigen::Vector3d::Constant(size_mm);
  o.jitter = 0.2;
  o.seed = seed;
  return meshing::make_box_tet_mesh(o);
}

// The cube's bottom face fixed and a central patch of its top face (|x - c|, |y - c| below
// half_width_mm) moved by push_mm: a local indentation with large compression under the patch.
inline fem::DirichletBoundary bottom_fixed_top_patch_pushed(const meshing::TetMesh& mesh, double size_mm,
                                                            double half_width_mm,
                                                            const Eigen::Vector3d& push_mm) {
  fem::DirichletBoundary bc;
  bc.fixed_nodes = nodes_where(mesh, [](const Eigen::Vector3d& x) { return x.z() < 1e-9; });
  const double centre = size_mm / 2;
  for (int n : nodes_where(mesh, [&](const Eigen::Vector3d& x) {
         return x.z() > size_mm - 1e-9 && std::abs(x.x() - centre) < half_width_mm &&
                std::abs(x.y() - centre) < half_width_mm;
       }))
    bc.prescribed.emplace_back(n, push_mm);
  return bc;
}

}  // namespace prostasim::testing
