// The static Newton's backtracking line search: a neo-Hookean push taken in one load step, which
// plain Newton cannot take (its steps invert elements or fail to converge), converges with the
// line search to the equilibrium reached in many small load steps.
#include <gtest/gtest.h>

#include "fem_test_meshes.hpp"
#include "prostasim/fem/static_solver.hpp"

namespace prostasim::fem {
using namespace prostasim::fem;
namespace {

TEST(NewtonLineSearch, OneLoadStepReachesTheEquilibriumOfManySmallOnes) {
  const meshing::TetMesh mesh = prostasim::testing::jittered_cube_mesh(2);
  auto material = prostasim::testing::make_material(10, 0.45);
  material.law = ElementFormulation::neo_hookean;
  ElasticBody body(mesh, {{1, material}});
  // 45 % of the height, and sideways.
  const DirichletBoundary bc =
      prostasim::testing::bottom_fixed_top_patch_pushed(mesh, 20, 6, Eigen::Vector3d(3, 0, -9));
  StaticOptions small_steps;
  small_steps.load_steps = 12;
  const StaticResult reference = solve_static(body, bc, {}, small_steps);
  ASSERT_TRUE(reference.summary.ok()) << reference.summary.message;

  StaticOptions one_step;
  one_step.load_steps = 1;
  one_step.max_newton_iterations = 60;
  StaticOptions plain = one_step;
  plain.max_step_halvings = 0;
  const StaticResult without = solve_static(body, bc, {}, plain);
  const StaticResult with = solve_static(body, bc, {}, one_step);
  std::cout << "plain Newton: " << without.summary.message << "\nline search: " << with.summary.message << "\n";
  EXPECT_FALSE(without.summary.ok());
  ASSERT_TRUE(with.summary.ok()) << with.summary.message;
  EXPECT_GT(with.step_halvings, 0);
  EXPECT_LT((with.displacement_mm - reference.displacement_mm).norm(), 1e-8 * reference.displacement_mm.norm());
}

}  // namespace
}  // namespace prostasim::fem
