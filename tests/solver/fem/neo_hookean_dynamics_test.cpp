// The neo-Hookean law through implicit Euler: a heavily damped push settles on the static
// neo-Hookean equilibrium (an independent solve: static Newton with load steps), not on the
// linear one.
#include <gtest/gtest.h>

#include "fem_test_meshes.hpp"
#include "prostasim/fem/implicit_euler.hpp"
#include "prostasim/fem/static_solver.hpp"

namespace prostasim::fem {
using namespace prostasim::fem;
namespace {

TEST(NeoHookeanDynamics, DampedPushSettlesOnTheStaticEquilibrium) {
  const meshing::TetMesh mesh = prostasim::testing::jittered_cube_mesh(8);
  auto material = prostasim::testing::make_material(10, 0.45);
  material.law = ElementFormulation::neo_hookean;
  ElasticBody body(mesh, {{1, material}});
  // A 6 mm push of a central top patch (30 % of the height): large local compression.
  const DirichletBoundary bc =
      prostasim::testing::bottom_fixed_top_patch_pushed(mesh, 20, 6, Eigen::Vector3d(0, 0, -6));
  StaticOptions s;
  s.load_steps = 6;
  const StaticResult equilibrium = solve_static(body, bc, {}, s);
  ASSERT_TRUE(equilibrium.summary.ok()) << equilibrium.summary.message;

  const int n = body.node_count();
  const DofMap dofs = bc.make_dof_map(n);
  ImplicitEulerOptions e;
  e.time_step_s = 0.05;
  e.rayleigh_alpha_per_s = 200.0;  // overdamped: settles within the hold
  ImplicitEuler euler(body, dofs, e);
  ASSERT_TRUE(euler.initialize().ok());
  const int ramp = 20, hold = 200;
  for (int step = 1; step <= ramp + hold; ++step) {
    const double scale = std::min(1.0, static_cast<double>(step) / ramp);
    const SolveSummary r = euler.step(bc.prescribed_vector(n, scale), {});
    ASSERT_TRUE(r.ok()) << "step " << step << ": " << r.message;
  }
  const double relative = (euler.displacement() - equilibrium.displacement_mm).norm() / equilibrium.displacement_mm.norm();
  std::cout << "settled vs static neo-Hookean: relative L2 " << relative << "; tangent refreshes "
            << euler.tangent_refreshes() << ", step halvings " << euler.step_halvings() << "\n";
  EXPECT_LT(relative, 1e-6);
  ElasticBody linear(mesh, prostasim::testing::single_material(1, 10, 0.45));
  const StaticResult lin = solve_static(linear, bc, {});
  ASSERT_TRUE(lin.summary.ok());
  EXPECT_GT((lin.displacement_mm - equilibrium.displacement_mm).norm(), 100 * relative * equilibrium.displacement_mm.norm());
}

}  // namespace
}  // namespace prostasim::fem
