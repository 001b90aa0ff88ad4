// P1 elasticity against exact properties: patch test, rigid motions, tangent vs finite differences.
#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "prostasim/pipeline/errors.hpp"

#include "fem_test_meshes.hpp"
#include "prostasim/fem/dirichlet_boundary.hpp"
#include "prostasim/fem/elastic_body.hpp"
#include "prostasim/fem/implicit_euler.hpp"
#include "prostasim/fem/static_solver.hpp"
#include "prostasim/fem/system_assembler.hpp"

namespace prostasim::fem {
using namespace prostasim::fem;
namespace {

meshing::TetMesh unstructured_cube(int cells, std::uint64_t seed = 7) {
  meshing::BoxMeshOptions o;
  o.nx = o.ny = o.nz = cells;
  o.size_mm = Eigen::Vector3d(10, 10, 10);
  o.jitter = 0.22;
  o.seed = seed;
  return meshing::make_box_tet_mesh(o);
}

Eigen::VectorXd field(const meshing::TetMesh& mesh, const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& u) {
  Eigen::VectorXd v(3 * mesh.nodes.size());
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n) v.segment<3>(3 * n) = u(mesh.nodes[n]);
  return v;
}

TEST(TetElement, StiffnessIsSymmetricWithRigidNullSpace) {
  const TetGeometry g = tet_geometry({Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1.2, 0.1, 0),
                                      Eigen::Vector3d(0.2, 0.9, 0.1), Eigen::Vector3d(0.1, 0.3, 1.1)});
  ASSERT_GT(g.volume_mm3, 0.0);
  const Matrix12d K = tet_linear_stiffness(g, 3.0, 1.5);
  EXPECT_LT((K - K.transpose()).norm(), 1e-12 * K.norm());
  Eigen::SelfAdjointEigenSolver<Matrix12d> eig(K);
  // Six rigid modes (zero), six deformation modes (positive).
  for (int i = 0; i < 6; ++i) EXPECT_LT(std::abs(eig.eigenvalues()[i]), 1e-10 * eig.eigenvalues()[11]);
  for (int i = 6; i < 12; ++i) EXPECT_GT(eig.eigenvalues()[i], 1e-3 * eig.eigenvalues()[11]);
}

TEST(TetElement, MassesConserveTotalMass) {
  const double V = 2.5, rho = 1e-6;
  const Matrix12d M = tet_consistent_mass(V, rho);
  // Total mass per direction: sum over one component's entries equals rho V.
  double sum = 0;
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) sum += M(3 * a, 3 * b);
  EXPECT_NEAR(sum, rho * V, 1e-18);
}

// Patch test: a linear displacement field imposed on the boundary of an unstructured mesh is
// reproduced exactly at every interior node.
TEST(Elasticity, PatchTestOnUnstructuredMesh) {
  const meshing::TetMesh mesh = unstructured_cube(5);
  ElasticBody body(mesh, prostasim::testing::single_material(1, 75.0, 0.495));
  Eigen::Matrix3d G;
  G << 0.01, -0.02, 0.005, 0.003, 0.015, -0.01, -0.004, 0.002, 0.02;
  const Eigen::Vector3d a(0.3, -0.1, 0.2);
  auto exact = [&](const Eigen::Vector3d& x) -> Eigen::Vector3d { return a + G * x; };
  DirichletBoundary bc;
  for (int n : prostasim::testing::box_boundary_nodes(mesh, Eigen::Vector3d::Zero(), Eigen::Vector3d::Constant(10)))
    bc.prescribed.emplace_back(n, exact(mesh.nodes[n]));
  const StaticResult r = solve_static(body, bc, {});
  ASSERT_TRUE(r.summary.ok()) << r.summary.message;
  const Eigen::VectorXd u_exact = field(mesh, exact);
  EXPECT_LT((r.displacement_mm - u_exact).cwiseAbs().maxCoeff(), 1e-10);
  // Interior reactions vanish (a linear field is an equilibrium state without body force).
  const DofMap dofs = bc.make_dof_map(body.node_count());
  EXPECT_LT(dofs.restrict_to_free(r.reaction_force_mN).cwiseAbs().maxCoeff(), 1e-10);
}

TEST(Elasticity, RigidTranslationGivesZeroForce) {
  const meshing::TetMesh mesh = unstructured_cube(3);
  for (auto formulation : {ElementFormulation::linear, ElementFormulation::corotational}) {
    ElasticBody body(mesh, prostasim::testing::single_material(1, 75.0, 0.495), {}, {formulation});
    Eigen::VectorXd f;
    ASSERT_TRUE(body.internal_force(field(mesh, [](const Eigen::Vector3d&) {
      return Eigen::Vector3d(3.0, -2.0, 7.5); }), f));
    // Round-off only: forces of a 1 mm strain would be ~1e3 mN here.
    EXPECT_LT(f.cwiseAbs().maxCoeff(), 1e-9) << to_string(formulation);
  }
}

TEST(Elasticity, CorotationalRigidRotationGivesZeroForceLinearDoesNot) {
  const meshing::TetMesh mesh = unstructured_cube(3);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.9, Eigen::Vector3d(1, 2, -1).normalized()).toRotationMatrix();
  const Eigen::Vector3d c(5, 5, 5), t(1, -2, 3);
  const Eigen::VectorXd u = field(mesh, [&](const Eigen::Vector3d& x) -> Eigen::Vector3d {
    return R * (x - c) + c + t - x; });
  ElasticBody corot(mesh, prostasim::testing::single_material(1, 75.0, 0.495), {}, {ElementFormulation::corotational});
  ElasticBody linear(mesh, prostasim::testing::single_material(1, 75.0, 0.495));
  Eigen::VectorXd f_corot, f_linear;
  ASSERT_TRUE(corot.internal_force(u, f_corot));
  linear.internal_force(u, f_linear);
  EXPECT_LT(f_corot.cwiseAbs().maxCoeff(), 1e-9 * f_linear.cwiseAbs().maxCoeff());
  EXPECT_GT(f_linear.cwiseAbs().maxCoeff(), 1.0);  // small strain theory sees strain in a rotation
}

// The corotational tangent (element and assembled) against central differences of the force at a
// strongly rotated and strained state.
TEST(Elasticity, CorotationalTangentMatchesFiniteDifferences) {
  const meshing::TetMesh mesh = unstructured_cube(2, 11);
  ElasticBody body(mesh, prostasim::testing::single_material(1, 75.0, 0.45), {}, {ElementFormulation::corotational});
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, 1, 0.2).normalized()).toRotationMatrix();
  Eigen::VectorXd u = field(mesh, [&](const Eigen::Vector3d& x) -> Eigen::Vector3d {
    const Eigen::Vector3d strained(x.x() * (1 + 0.08 * std::sin(x.y())), x.y() + 0.05 * x.z(), 0.95 * x.z());
    return R * strained - x; });
  DofMap all(body.node_count(), {});
  SystemAssembler assembler(body, all);
  SparseMatrix K = assembler.make_matrix();
  assembler.assemble_stiffness(u, K);
  const Eigen::MatrixXd Kd(K);
  const double h = 1e-6;
  double max_error = 0.0;
  Eigen::VectorXd fp, fm;
  for (int d = 0; d < body.dof_count(); ++d) {
    Eigen::VectorXd up = u, um = u;
    up[d] += h;
    um[d] -= h;
    ASSERT_TRUE(body.internal_force(up, fp));
    ASSERT_TRUE(body.internal_force(um, fm));
    const Eigen::VectorXd column = (fp - fm) / (2 * h);
    max_error = std::max(max_error, (column - Kd.col(d)).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(max_error, 1e-6 * Kd.cwiseAbs().maxCoeff());
  // The SOFA stiffness R K0 R^T is not the tangent at a strained state: the check can fail.
  ElasticBody sofa(mesh, prostasim::testing::single_material(1, 75.0, 0.45), {},
                   {ElementFormulation::corotational, CorotationalTangent::rotated});
  SystemAssembler sofa_assembler(sofa, all);
  SparseMatrix Ks = sofa_assembler.make_matrix();
  sofa_assembler.assemble_stiffness(u, Ks);
  EXPECT_GT((Eigen::MatrixXd(Ks) - Kd).cwiseAbs().maxCoeff(), 1e-3 * Kd.cwiseAbs().maxCoeff());
}

TEST(Elasticity, CorotationalMatchesLinearForSmallDisplacements) {
  const meshing::TetMesh mesh = unstructured_cube(3);
  Material m;
  m.young_modulus_kpa = 10;
  m.poisson_ratio = 0.3;
  ElasticBody linear(mesh, {{1, m}});
  ElasticBody corot(mesh, {{1, m}}, {}, {ElementFormulation::corotational});
  DirichletBoundary bc;
  bc.fixed_nodes = prostasim::testing::nodes_where(mesh, [](const Eigen::Vector3d& x) { return x.z() < 1e-9; });
  for (int n : prostasim::testing::nodes_where(mesh, [](const Eigen::Vector3d& x) { return x.z() > 10 - 1e-9; }))
    bc.prescribed.emplace_back(n, Eigen::Vector3d(1e-4, 0, -1e-4));
  const StaticResult a = solve_static(linear, bc, {});
  const StaticResult b = solve_static(corot, bc, {});
  ASSERT_TRUE(a.summary.ok() && b.summary.ok()) << b.summary.message;
  EXPECT_LT((a.displacement_mm - b.displacement_mm).norm(), 1e-3 * a.displacement_mm.norm());
  EXPECT_GE(b.summary.iterations, 2);  // Newton ran
}

TEST(Elasticity, CorotationalLargeRotationOfClampedBlockIsRigid) {
  // Prescribe a 90 degree rigid rotation on the whole boundary: the interior follows rigidly.
  const meshing::TetMesh mesh = unstructured_cube(3);
  ElasticBody corot(mesh, prostasim::testing::single_material(1, 10.0, 0.3), {}, {ElementFormulation::corotational});
  const Eigen::Matrix3d R = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  auto rigid = [&](const Eigen::Vector3d& x) -> Eigen::Vector3d { return R * x - x; };
  DirichletBoundary bc;
  for (int n : prostasim::testing::box_boundary_nodes(mesh, Eigen::Vector3d::Zero(), Eigen::Vector3d::Constant(10)))
    bc.prescribed.emplace_back(n, rigid(mesh.nodes[n]));
  StaticOptions options;
  options.load_steps = 6;  // 15 degrees per step keeps the Newton start uninverted
  const StaticResult r = solve_static(corot, bc, {}, options);
  ASSERT_TRUE(r.summary.ok()) << r.summary.message;
  EXPECT_LT((r.displacement_mm - field(mesh, rigid)).cwiseAbs().maxCoeff(), 1e-8);
}

// Implicit Euler on a corotational block whose top and bottom faces follow x = R S X: a rotation
// of 40 degrees about a skew axis and a uniaxial stretch S = diag(1 - nu e, 1 - nu e, 1 + e),
// e = 0.1, ramped over four steps and held, at a time step long enough to be quasi-static; the
// side faces are free. The exact answer is homogeneous: in the rotated frame the element strain
// U - I = S - I is the uniaxial Hooke state (side faces traction-free), so every node is at
// R S X - X. Linear elements see the rotation as strain and miss it. With the tangent
// refactorised in every iteration Newton converges quadratically; the cached-factor (modified)
// Newton converges too, only linearly.
namespace {
struct RotatedStretchRun {
  Eigen::VectorXd displacement;
  std::vector<std::vector<double>> residuals;  // per step
  int iterations = 0;
  bool all_ok = true;
  std::string message;  // of the first failed step
};

enum class NewtonKind { full, cached_with_refresh, cached_only };

RotatedStretchRun run_rotated_stretch(const meshing::TetMesh& mesh, const ElasticBody& body, NewtonKind kind,
                                      const std::function<Eigen::Vector3d(const Eigen::Vector3d&, double)>& target) {
  const auto boundary = prostasim::testing::nodes_where(
      mesh, [](const Eigen::Vector3d& x) { return std::abs(x.z()) < 1e-9 || std::abs(x.z() - 10.0) < 1e-9; });
  const DofMap dofs = DofMap::from_constrained_nodes(body.node_count(), boundary);
  ImplicitEulerOptions options;
  options.time_step_s = 1.0;
  options.refactorise_each_iteration = kind == NewtonKind::full;
  if (kind == NewtonKind::cached_only) options.refresh_contraction = 0.0;  // plain modified Newton
  options.newton_tolerance = 1e-11;  // the cached-factor iteration floors near 1e-12
  options.max_newton_iterations = 60;
  ImplicitEuler euler(body, dofs, options);
  EXPECT_TRUE(euler.initialize().ok());
  RotatedStretchRun run;
  for (int step = 1; step <= 6; ++step) {
    const double fraction = std::min(1.0, step / 4.0);
    Eigen::VectorXd prescribed = Eigen::VectorXd::Zero(body.dof_count());
    for (int n : boundary) prescribed.segment<3>(3 * n) = target(mesh.nodes[n], fraction);
    const SolveSummary s = euler.step(prescribed, {});
    if (!s.ok()) {
      run.all_ok = false;
      run.message = "step " + std::to_string(step) + ": " + s.message;
      break;
    }
    run.residuals.push_back(euler.last_newton_residuals());
    run.iterations += s.iterations;
  }
  run.displacement = euler.displacement();
  return run;
}
}  // namespace

TEST(CorotationalImplicitEuler, RotatedStretchedBlockReachesTheHomogeneousAnswerWithQuadraticNewton) {
  const meshing::TetMesh mesh = unstructured_cube(3);
  const double nu = 0.45, e = 0.1;
  ElasticBody body(mesh, prostasim::testing::single_material(1, 10.0, nu), {}, {ElementFormulation::corotational});
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, 3).normalized();
  const Eigen::Vector3d stretch(1.0 - nu * e, 1.0 - nu * e, 1.0 + e);
  auto target = [&](const Eigen::Vector3d& x, double fraction) -> Eigen::Vector3d {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(fraction * 40.0 * M_PI / 180.0, axis).toRotationMatrix();
    const Eigen::Vector3d s = Eigen::Vector3d::Ones() + fraction * (stretch - Eigen::Vector3d::Ones());
    return R * s.asDiagonal() * x - x;
  };
  const RotatedStretchRun full = run_rotated_stretch(mesh, body, NewtonKind::full, target);
  ASSERT_TRUE(full.all_ok) << full.message;
  const Eigen::VectorXd exact = field(mesh, [&](const Eigen::Vector3d& x) { return target(x, 1.0); });
  EXPECT_LT((full.displacement - exact).cwiseAbs().maxCoeff(), 1e-7);
  // Quadratic: e_{k+1} <= C e_k^2 for residuals normalised by the step's first one (C = 10 is
  // loose), while above the round-off floor of the force scale.
  double force_scale = 0.0;
  for (const auto& r : full.residuals) force_scale = std::max(force_scale, r.at(0));
  int quadratic_pairs = 0;
  for (const auto& r : full.residuals)
    for (std::size_t k = 0; k + 1 < r.size(); ++k) {
      const double err = r[k] / r[0], next = r[k + 1] / r[0];
      if (err > 1e-1 || r[k + 1] < 1e-12 * force_scale) continue;
      EXPECT_LE(next, 10.0 * err * err) << "iteration " << k << ": " << err << " -> " << next;
      ++quadratic_pairs;
    }
  EXPECT_GE(quadratic_pairs, 4);
  // The default: the cached reference factor, refreshed at the current tangent when it contracts
  // slowly. Same answer.
  const RotatedStretchRun refreshed = run_rotated_stretch(mesh, body, NewtonKind::cached_with_refresh, target);
  ASSERT_TRUE(refreshed.all_ok) << refreshed.message;
  EXPECT_LT((refreshed.displacement - exact).cwiseAbs().maxCoeff(), 1e-7);
  // Why the refresh exists: with only the reference factor, 10-degree steps of a rotated boundary
  // do not converge (the reference tangent misses the rotated one by far more than a contraction).
  EXPECT_FALSE(run_rotated_stretch(mesh, body, NewtonKind::cached_only, target).all_ok);
  // Linear elements see the rotation as strain: the same run is far from the answer.
  ElasticBody linear(mesh, prostasim::testing::single_material(1, 10.0, nu));
  const RotatedStretchRun lin = run_rotated_stretch(mesh, linear, NewtonKind::cached_only, target);
  ASSERT_TRUE(lin.all_ok) << lin.message;
  EXPECT_GT((lin.displacement - exact).cwiseAbs().maxCoeff(), 0.1);
}

TEST(Elasticity, MissingMaterialNamesTheOrgan) {
  meshing::TetMesh mesh = unstructured_cube(2);
  mesh.tet_organ[3] = 2;
  mesh.organ_names[2] = "prostate";
  try {
    ElasticBody body(mesh, prostasim::testing::single_material(1, 10.0, 0.3));
    FAIL() << "expected InputError";
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("prostate"), std::string::npos) << e.what();
  }
}

TEST(Elasticity, InvertedTetrahedronIsRejected) {
  meshing::TetMesh mesh = unstructured_cube(2);
  std::swap(mesh.tets[5][0], mesh.tets[5][1]);
  EXPECT_THROW(ElasticBody(mesh, prostasim::testing::single_material(1, 10.0, 0.3)), pipeline::InputError);
}

TEST(Elasticity, RigidOrganTetsCarryNothing) {
  meshing::BoxMeshOptions o;
  o.size_mm = Eigen::Vector3d(10, 10, 10);
  meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
  meshing::tag_tets_by_centroid(mesh, [](const Eigen::Vector3d& c) { return c.z() < 5 ? 5 : 1; },
                       {{1, "adipose"}, {5, "pubic_bone"}});
  ElasticBody body(mesh, prostasim::testing::single_material(1, 10.0, 0.3), {5});
  EXPECT_EQ(body.active_tets().size(), mesh.tets.size() / 2);
  EXPECT_NEAR(body.total_volume_mm3(), 500.0, 1e-9);
  EXPECT_NEAR(body.lumped_node_masses().sum(), 500.0 * 1e-6, 1e-15);
}

TEST(Elasticity, LumpedAndConsistentMassAgreeOnRigidMotion) {
  const meshing::TetMesh mesh = unstructured_cube(3);
  ElasticBody body(mesh, prostasim::testing::single_material(1, 10.0, 0.3, 1200.0));
  const Eigen::VectorXd v = field(mesh, [](const Eigen::Vector3d&) { return Eigen::Vector3d(1, 0, 0); });
  Eigen::VectorXd a, b;
  body.apply_mass(MassKind::lumped, v, a);
  body.apply_mass(MassKind::consistent, v, b);
  EXPECT_NEAR(a.sum(), 1000.0 * 1200e-9, 1e-15);  // momentum = total mass
  EXPECT_NEAR(b.sum(), a.sum(), 1e-15);
}

}  // namespace
}  // namespace prostasim::fem
