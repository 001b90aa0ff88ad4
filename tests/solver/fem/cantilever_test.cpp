// Cantilever bending of a tetrahedral beam against Timoshenko beam theory.
#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Geometry>

#include "fem_test_meshes.hpp"
#include "prostasim/fem/dirichlet_boundary.hpp"
#include "prostasim/fem/static_solver.hpp"

namespace prostasim::fem {
using namespace prostasim::fem;
namespace {

struct CantileverResult {
  double deflection_mm;  // load-weighted mean vertical displacement of the end face
  int free_dofs;
};

// Beam along x: length L, square section b x b, clamped at x = 0, total shear force P (-z) as a
// uniform traction on the end face x = L. nu = 0: no anticlastic or clamp-Poisson effects, so 3D
// elasticity and Timoshenko theory (shear coefficient 5/6 for a rectangle at nu = 0) coincide up
// to Saint-Venant end zones of size ~b.
CantileverResult solve_cantilever(int cells_across, double L, double b, double E, double P) {
  meshing::BoxMeshOptions o;
  o.nx = static_cast<int>(std::lround(cells_across * L / b));
  o.ny = o.nz = cells_across;
  o.size_mm = Eigen::Vector3d(L, b, b);
  const meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
  ElasticBody body(mesh, prostasim::testing::single_material(1, E, 0.0));
  DirichletBoundary bc;
  bc.fixed_nodes = prostasim::testing::nodes_where(mesh, [](const Eigen::Vector3d& x) { return x.x() < 1e-9; });
  // Consistent load of a uniform traction: each end-face triangle gives area/3 to its nodes.
  Eigen::VectorXd weight = Eigen::VectorXd::Zero(mesh.nodes.size());
  static const int faces[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
  for (const auto& tet : mesh.tets)
    for (const auto& f : faces) {
      const Eigen::Vector3d& a = mesh.nodes[tet[f[0]]];
      const Eigen::Vector3d& c1 = mesh.nodes[tet[f[1]]];
      const Eigen::Vector3d& c2 = mesh.nodes[tet[f[2]]];
      if (std::abs(a.x() - L) > 1e-9 || std::abs(c1.x() - L) > 1e-9 || std::abs(c2.x() - L) > 1e-9)
        continue;
      const double area = 0.5 * (c1 - a).cross(c2 - a).norm();
      for (int i = 0; i < 3; ++i) weight[tet[f[i]]] += area / 3.0;
    }
  EXPECT_NEAR(weight.sum(), b * b, 1e-12);
  Eigen::VectorXd force = Eigen::VectorXd::Zero(body.dof_count());
  for (int n = 0; n < body.node_count(); ++n) force[3 * n + 2] = -P * weight[n] / (b * b);
  const StaticResult r = solve_static(body, bc, force);
  EXPECT_TRUE(r.summary.ok()) << r.summary.message;
  double work = 0.0;
  for (int n = 0; n < body.node_count(); ++n) work += weight[n] / (b * b) * r.displacement_mm[3 * n + 2];
  return {-work, bc.make_dof_map(body.node_count()).free_count()};
}

TEST(Cantilever, TipDeflectionMatchesTimoshenkoBeamTheory) {
  const double L = 10.0, b = 1.0, E = 1000.0, P = 1.0;
  const double I = b * b * b * b / 12.0, A = b * b, G = E / 2.0, kappa = 5.0 / 6.0;
  const double bending = P * L * L * L / (3.0 * E * I), shear = P * L / (kappa * G * A);
  const double theory = bending + shear;
  std::vector<double> deflection;
  for (int cells : {2, 4, 8}) {
    const CantileverResult r = solve_cantilever(cells, L, b, E, P);
    deflection.push_back(r.deflection_mm);
    std::cout << "cells across " << cells << ": tip deflection " << r.deflection_mm << " mm, theory "
              << theory << " mm, ratio " << r.deflection_mm / theory << " (" << r.free_dofs
              << " free DOFs)\n";
  }
  // P1 tetrahedra are too stiff in bending (shear locking of linear elements): the deflection
  // approaches theory from below with error O(h^2) (energy error O(h) squared).
  EXPECT_LT(deflection[0], deflection[1]);
  EXPECT_LT(deflection[1], deflection[2]);
  const double extrapolated = deflection[2] + (deflection[2] - deflection[1]) / 3.0;  // Richardson, p = 2
  std::cout << "Richardson extrapolation " << extrapolated << " mm, ratio " << extrapolated / theory << "\n";
  // Tolerances for this mesh (Kuhn 6-tet split, aspect 1, 8 cells across, L/b = 10): the finest
  // mesh is 5.2% too stiff, and its error shrank by 3.4x on the last halving (approaching the
  // asymptotic 4x), so a 6% bound on it and 2% on the p = 2 Richardson value (observed 1.0%:
  // the remainder is the not-yet-asymptotic extrapolation plus O(b/L)^2 end effects) are what
  // P1 theory allows; a wrong stiffness (E, I, shear) or load would miss them by far more.
  const double error_ratio = (theory - deflection[1]) / (theory - deflection[2]);
  std::cout << "error ratio on the last halving " << error_ratio << "\n";
  EXPECT_GT(error_ratio, 3.0);
  EXPECT_NEAR(deflection[2] / theory, 1.0, 0.06);
  EXPECT_NEAR(extrapolated / theory, 1.0, 0.02);
}

}  // namespace
}  // namespace prostasim::fem
