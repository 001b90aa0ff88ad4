// Convergence orders against exact solutions: P1 in space (L2, order 2) and backward Euler in
// time (order 1).
#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Dense>

#include "fem_test_meshes.hpp"
#include "prostasim/fem/dirichlet_boundary.hpp"
#include "prostasim/fem/implicit_euler.hpp"
#include "prostasim/fem/static_solver.hpp"
#include "prostasim/fem/system_assembler.hpp"

namespace prostasim::fem {
using namespace prostasim::fem;
namespace {

// u = c phi(x), phi = sin(pi x) sin(pi y) sin(pi z) on the unit cube (zero on the boundary);
// f = -div sigma = 3 pi^2 mu phi c - (lambda + mu) Hess(phi) c.
struct Manufactured {
  double lambda, mu;
  Eigen::Vector3d c{0.01, -0.02, 0.015};
  Eigen::Vector3d displacement(const Eigen::Vector3d& x) const {
    return c * std::sin(M_PI * x.x()) * std::sin(M_PI * x.y()) * std::sin(M_PI * x.z());
  }
  Eigen::Vector3d body_force(const Eigen::Vector3d& x) const {
    const Eigen::Vector3d s(std::sin(M_PI * x.x()), std::sin(M_PI * x.y()), std::sin(M_PI * x.z()));
    const Eigen::Vector3d k(std::cos(M_PI * x.x()), std::cos(M_PI * x.y()), std::cos(M_PI * x.z()));
    const double phi = s.prod();
    Eigen::Matrix3d H;
    H << -phi, k.x() * k.y() * s.z(), k.x() * s.y() * k.z(),
        k.x() * k.y() * s.z(), -phi, s.x() * k.y() * k.z(),
        k.x() * s.y() * k.z(), s.x() * k.y() * k.z(), -phi;
    H *= M_PI * M_PI;
    return 3 * M_PI * M_PI * mu * phi * c - (lambda + mu) * H * c;
  }
};

double l2_error(const meshing::TetMesh& mesh, const Eigen::VectorXd& u, const Manufactured& exact) {
  // Keast 5-point rule per tetrahedron (the P1 interpolant is linear inside each tet).
  static const double a = 0.5, b = 1.0 / 6.0;
  static const double points[5][4] = {
      {0.25, 0.25, 0.25, 0.25}, {a, b, b, b}, {b, a, b, b}, {b, b, a, b}, {b, b, b, a}};
  static const double weights[5] = {-0.8, 0.45, 0.45, 0.45, 0.45};
  double sum = 0.0;
  for (const auto& tet : mesh.tets) {
    std::array<Eigen::Vector3d, 4> x;
    for (int i = 0; i < 4; ++i) x[i] = mesh.nodes[tet[i]];
    const double V = tet_geometry(x).volume_mm3;
    for (int q = 0; q < 5; ++q) {
      Eigen::Vector3d p = Eigen::Vector3d::Zero(), uh = Eigen::Vector3d::Zero();
      for (int i = 0; i < 4; ++i) {
        p += points[q][i] * x[i];
        uh += points[q][i] * u.segment<3>(3 * tet[i]);
      }
      sum += weights[q] * V * (uh - exact.displacement(p)).squaredNorm();
    }
  }
  return std::sqrt(sum);
}

TEST(Convergence, ManufacturedSolutionConvergesAtSecondOrderInL2) {
  Material m = prostasim::testing::make_material(1.0, 0.3);
  const Manufactured exact{m.lame_lambda_kpa(), m.lame_mu_kpa()};
  std::vector<double> errors;
  for (int cells : {4, 8, 16}) {
    meshing::BoxMeshOptions o;
    o.nx = o.ny = o.nz = cells;
    const meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
    ElasticBody body(mesh, {{1, m}});
    DirichletBoundary bc;
    bc.fixed_nodes = prostasim::testing::box_boundary_nodes(mesh, Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones());
    const Eigen::VectorXd load =
        body.body_force_load([&](const Eigen::Vector3d& x) { return exact.body_force(x); });
    const StaticResult r = solve_static(body, bc, load);
    ASSERT_TRUE(r.summary.ok()) << r.summary.message;
    errors.push_back(l2_error(mesh, r.displacement_mm, exact));
  }
  const double rate_coarse = std::log2(errors[0] / errors[1]);
  const double rate_fine = std::log2(errors[1] / errors[2]);
  std::cout << "L2 errors " << errors[0] << " " << errors[1] << " " << errors[2] << ", rates "
            << rate_coarse << " " << rate_fine << "\n";
  EXPECT_GT(rate_fine, 1.85);
  EXPECT_LT(rate_fine, 2.3);
  EXPECT_GT(rate_coarse, 1.6);
}

// Backward Euler against the exact solution of the semi-discrete system M u'' + K u = 0 from the
// generalised eigenproblem (modal superposition), for dt, dt/2, dt/4: error ratio -> 2.
class BackwardEulerOrder : public ::testing::TestWithParam<MassKind> {};

TEST_P(BackwardEulerOrder, ConvergesAtFirstOrderInTime) {
  meshing::BoxMeshOptions o;
  o.nx = 4, o.ny = 1, o.nz = 1;
  o.size_mm = Eigen::Vector3d(40, 10, 10);
  const meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
  ElasticBody body(mesh, prostasim::testing::single_material(1, 10.0, 0.3));
  DirichletBoundary bc;
  bc.fixed_nodes = prostasim::testing::nodes_where(mesh, [](const Eigen::Vector3d& x) { return x.x() < 1e-9; });
  const DofMap dofs = bc.make_dof_map(body.node_count());
  SystemAssembler assembler(body, dofs);
  SparseMatrix K = assembler.make_matrix(), M = assembler.make_matrix();
  assembler.assemble_stiffness(Eigen::VectorXd::Zero(body.dof_count()), K);
  assembler.assemble_mass(GetParam(), M);
  const Eigen::MatrixXd Kd(K), Md(M);
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> modes(Kd, Md);
  ASSERT_EQ(modes.info(), Eigen::Success);
  const Eigen::VectorXd omega = modes.eigenvalues().cwiseSqrt();
  const Eigen::MatrixXd& Phi = modes.eigenvectors();  // M-orthonormal
  // Initial state: the static deflection under a tip load, released at t = 0 with zero velocity.
  Eigen::VectorXd f = Eigen::VectorXd::Zero(body.dof_count());
  for (int n : prostasim::testing::nodes_where(mesh, [](const Eigen::Vector3d& x) { return x.x() > 40 - 1e-9; }))
    f[3 * n + 2] = -1.0;
  const Eigen::VectorXd u0_free = Eigen::MatrixXd(K).llt().solve(dofs.restrict_to_free(f));
  Eigen::VectorXd q0 = Phi.transpose() * Md * u0_free;
  // Keep the modes up to 3 omega_1: backward Euler damps stiff modes to zero within a few steps,
  // an O(1) error that is not in the asymptotic regime for any practical dt.
  for (int i = 0; i < q0.size(); ++i)
    if (omega[i] > 3.0 * omega[0]) q0[i] = 0.0;
  const Eigen::VectorXd u_init = Phi * q0;
  const double period = 2 * M_PI / omega[0];
  const double T = 0.5 * period;
  // Exact free-DOF state at T.
  const Eigen::VectorXd exact = Phi * (q0.array() * (omega.array() * T).cos()).matrix();

  std::vector<double> errors;
  const double dt0 = T / 400;
  for (int refine : {1, 2, 4}) {
    ImplicitEulerOptions options;
    options.mass = GetParam();
    const int steps = static_cast<int>(std::ceil(T / dt0)) * refine;
    options.time_step_s = T / steps;
    ImplicitEuler euler(body, dofs, options);
    ASSERT_TRUE(euler.initialize().ok());
    Eigen::VectorXd u_start = Eigen::VectorXd::Zero(body.dof_count());
    dofs.scatter_free(u_init, u_start);
    euler.set_state(u_start, Eigen::VectorXd::Zero(body.dof_count()));
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(body.dof_count());
    for (int s = 0; s < steps; ++s) ASSERT_TRUE(euler.step(zero, {}).ok());
    EXPECT_NEAR(euler.time_s(), T, 1e-9 * T);
    errors.push_back((dofs.restrict_to_free(euler.displacement()) - exact).norm() / u_init.norm());
  }
  const double r1 = errors[0] / errors[1], r2 = errors[1] / errors[2];
  std::cout << "relative errors " << errors[0] << " " << errors[1] << " " << errors[2]
            << ", ratios " << r1 << " " << r2 << "\n";
  EXPECT_NEAR(r2, 2.0, 0.05);
  EXPECT_NEAR(r1, 2.0, 0.1);
}

INSTANTIATE_TEST_SUITE_P(Mass, BackwardEulerOrder,
                         ::testing::Values(MassKind::lumped, MassKind::consistent),
                         [](const auto& info) { return std::string(to_string(info.param)); });

// Corotational implicit Euler reduces to the linear one for small motions.
TEST(ImplicitEuler, CorotationalAgreesWithLinearForSmallMotion) {
  meshing::BoxMeshOptions o;
  o.nx = 4, o.ny = 2, o.nz = 2;
  o.size_mm = Eigen::Vector3d(20, 10, 10);
  const meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
  ElasticBody linear(mesh, prostasim::testing::single_material(1, 10.0, 0.45));
  ElasticBody corot(mesh, prostasim::testing::single_material(1, 10.0, 0.45), {}, {ElementFormulation::corotational});
  DirichletBoundary bc;
  bc.fixed_nodes = prostasim::testing::nodes_where(mesh, [](const Eigen::Vector3d& x) { return x.x() < 1e-9; });
  for (int n : prostasim::testing::nodes_where(mesh, [](const Eigen::Vector3d& x) { return x.x() > 20 - 1e-9; }))
    bc.prescribed.emplace_back(n, Eigen::Vector3d(0, 0, 1e-3));
  const DofMap dofs = bc.make_dof_map(linear.node_count());
  ImplicitEulerOptions options;
  options.rayleigh_alpha_per_s = 1.0;
  options.rayleigh_beta_s = 0.01;
  ImplicitEuler a(linear, dofs, options), b(corot, dofs, options);
  ASSERT_TRUE(a.initialize().ok());
  ASSERT_TRUE(b.initialize().ok());
  for (int s = 1; s <= 20; ++s) {
    const Eigen::VectorXd prescribed = bc.prescribed_vector(linear.node_count(), std::min(1.0, s / 10.0));
    ASSERT_TRUE(a.step(prescribed, {}).ok());
    const SolveSummary sb = b.step(prescribed, {});
    ASSERT_TRUE(sb.ok()) << sb.message;
  }
  EXPECT_LT((a.displacement() - b.displacement()).norm(), 1e-3 * a.displacement().norm());
}

}  // namespace
}  // namespace prostasim::fem
