// The compressible neo-Hookean tetrahedron against exact properties: its tangent against central
// differences of its force, its force against differences of its energy, the large-strain patch
// test (a homogeneous F on the boundary is reproduced inside, with the analytic first Piola
// stress), zero force under rigid rotation, and the linear law at small strain.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include "fem_test_meshes.hpp"
#include "prostasim/fem/dirichlet_boundary.hpp"
#include "prostasim/fem/elastic_body.hpp"
#include "prostasim/fem/neo_hookean_element.hpp"
#include "prostasim/fem/static_solver.hpp"

namespace prostasim::fem {
using namespace prostasim::fem;
namespace {

const TetGeometry kTet = tet_geometry({Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(3.1, 0.4, -0.2),
                                       Eigen::Vector3d(0.5, 2.7, 0.3), Eigen::Vector3d(-0.3, 0.6, 2.9)});

// The textbook closed form, written independently of the element code.
Eigen::Matrix3d analytic_first_piola(const NeoHookeanParameters& p, const Eigen::Matrix3d& F) {
  const double J = F.determinant();
  const Eigen::Matrix3d H = F.inverse().transpose();
  const double I1 = (F.transpose() * F).trace();
  return p.shear_modulus_kpa * std::pow(J, -2.0 / 3.0) * (F - I1 / 3.0 * H) +
         p.bulk_modulus_kpa * (J - 1.0) * J * H;
}

Vector12d random_displacements(std::mt19937& rng, double size) {
  std::uniform_real_distribution<double> d(-size, size);
  Vector12d u;
  for (int i = 0; i < 12; ++i) u[i] = d(rng);
  return u;
}

TEST(NeoHookean, ParametersAreCalculixC10AndD1) {
  const auto p = NeoHookeanParameters::from_young_poisson(75.0, 0.495);
  EXPECT_NEAR(p.c10_kpa(), 75.0 / (4.0 * 1.495), 1e-12);
  EXPECT_NEAR(p.d1_per_kpa(), 6.0 * (1.0 - 0.99) / 75.0, 1e-15);
}

TEST(NeoHookean, TangentMatchesCentralDifferencesOfTheForce) {
  std::mt19937 rng(11);
  for (double nu : {0.3, 0.45, 0.495}) {
    const auto p = NeoHookeanParameters::from_young_poisson(75.0, nu);
    for (int trial = 0; trial < 5; ++trial) {
      const Vector12d u = random_displacements(rng, 0.5);  // strains of ~30 %
      const auto state = neo_hookean_state(kTet, p, u);
      ASSERT_FALSE(state.inverted);
      ASSERT_GT(state.det_F, 0.3);
      const Matrix12d K = neo_hookean_tangent(kTet, p, u);
      Matrix12d fd;
      const double h = 1e-5;
      for (int j = 0; j < 12; ++j) {
        Vector12d up = u, um = u;
        up[j] += h;
        um[j] -= h;
        fd.col(j) = (neo_hookean_state(kTet, p, up).force - neo_hookean_state(kTet, p, um).force) / (2 * h);
      }
      const double relative = (K - fd).norm() / K.norm();
      EXPECT_LT(relative, 1e-6) << "nu " << nu << " trial " << trial;
      EXPECT_LT((K - K.transpose()).norm(), 1e-12 * K.norm());
    }
  }
}

TEST(NeoHookean, ForceIsTheGradientOfTheCalculixEnergy) {
  std::mt19937 rng(5);
  const auto p = NeoHookeanParameters::from_young_poisson(10.0, 0.45);
  const Vector12d u = random_displacements(rng, 0.4);
  const Vector12d f = neo_hookean_state(kTet, p, u).force;
  auto energy = [&](const Vector12d& v) {
    // W = C10 (I1bar - 3) + (J - 1)^2 / D1 in CalculiX's parameters.
    const Eigen::Matrix3d F = element_deformation_gradient(kTet, v);
    const double J = F.determinant();
    const double I1_bar = (F.transpose() * F).trace() * std::pow(J, -2.0 / 3.0);
    return kTet.volume_mm3 * (p.c10_kpa() * (I1_bar - 3.0) + (J - 1.0) * (J - 1.0) / p.d1_per_kpa());
  };
  Vector12d fd;
  const double h = 1e-6;
  for (int j = 0; j < 12; ++j) {
    Vector12d up = u, um = u;
    up[j] += h;
    um[j] -= h;
    fd[j] = (energy(up) - energy(um)) / (2 * h);
  }
  EXPECT_LT((f - fd).norm(), 1e-7 * f.norm());
  EXPECT_NEAR(neo_hookean_energy_density(p, element_deformation_gradient(kTet, u)) * kTet.volume_mm3,
              energy(u), 1e-12 * energy(u));
}

TEST(NeoHookean, InvertedElementIsReported) {
  const auto p = NeoHookeanParameters::from_young_poisson(10.0, 0.45);
  Vector12d u = Vector12d::Zero();
  u.segment<3>(9) = Eigen::Vector3d(0.0, 0.0, -6.0);  // node 3 through the opposite face
  const auto state = neo_hookean_state(kTet, p, u);
  EXPECT_TRUE(state.inverted);
  EXPECT_LT(state.det_F, 0.0);
}

meshing::TetMesh jittered_box(int cells, std::uint64_t seed) {
  meshing::BoxMeshOptions o;
  o.nx = o.ny = o.nz = cells;
  o.size_mm = Eigen::Vector3d(20, 20, 20);
  o.jitter = 0.2;
  o.seed = seed;
  return meshing::make_box_tet_mesh(o);
}

// Large-strain patch test: x = F X on the boundary of an unstructured box. The homogeneous
// state is an equilibrium for any hyperelastic law, so Newton must reproduce it inside, and the
// boundary reactions R_a satisfy sum_a R_a X_a^T = P V (the virial of a homogeneous stress).
TEST(NeoHookean, LargeStrainPatchTestReproducesHomogeneousDeformation) {
  const meshing::TetMesh mesh = jittered_box(4, 3);
  const double E = 75.0, nu = 0.45;
  auto material = prostasim::testing::make_material(E, nu);
  material.law = ElementFormulation::neo_hookean;
  ElasticBody body(mesh, {{1, material}});
  Eigen::Matrix3d F;
  F << 1.25, 0.15, 0.0, -0.05, 0.85, 0.1, 0.08, -0.12, 1.1;  // stretches 0.8-1.3, shear ~0.15
  DirichletBoundary bc;
  for (int n : prostasim::testing::box_boundary_nodes(mesh, Eigen::Vector3d::Zero(), Eigen::Vector3d::Constant(20)))
    bc.prescribed.emplace_back(n, (F - Eigen::Matrix3d::Identity()) * mesh.nodes[n]);
  StaticOptions options;
  options.load_steps = 4;
  const StaticResult r = solve_static(body, bc, {}, options);
  ASSERT_TRUE(r.summary.ok()) << r.summary.message;
  double max_error = 0.0;
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n)
    max_error = std::max(max_error, (r.displacement_mm.segment<3>(3 * n) -
                                     (F - Eigen::Matrix3d::Identity()) * mesh.nodes[n]).norm());
  EXPECT_LT(max_error, 1e-9);
  Eigen::Matrix3d virial = Eigen::Matrix3d::Zero();
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n)
    virial += r.reaction_force_mN.segment<3>(3 * n) * mesh.nodes[n].transpose();
  const Eigen::Matrix3d P = analytic_first_piola(NeoHookeanParameters::from_young_poisson(E, nu), F);
  EXPECT_LT((virial / body.total_volume_mm3() - P).norm(), 1e-9 * P.norm());
  // Interior nodes carry no force.
  const DofMap dofs = bc.make_dof_map(body.node_count());
  EXPECT_LT(dofs.restrict_to_free(r.reaction_force_mN).cwiseAbs().maxCoeff(), 1e-9 * P.norm());
}

TEST(NeoHookean, FirstPiolaMatchesEnergyDifferences) {
  const auto p = NeoHookeanParameters::from_young_poisson(75.0, 0.495);
  Eigen::Matrix3d F;
  F << 1.1, 0.2, -0.05, 0.0, 0.9, 0.15, 0.1, 0.0, 1.05;
  Eigen::Matrix3d P;
  ASSERT_TRUE(neo_hookean_first_piola(p, F - Eigen::Matrix3d::Identity(), P));
  Eigen::Matrix3d fd;
  const double h = 1e-6;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      Eigen::Matrix3d Fp = F, Fm = F;
      Fp(i, j) += h;
      Fm(i, j) -= h;
      fd(i, j) = (neo_hookean_energy_density(p, Fp) - neo_hookean_energy_density(p, Fm)) / (2 * h);
    }
  EXPECT_LT((P - fd).norm(), 1e-7 * P.norm());
  EXPECT_LT((P - analytic_first_piola(p, F)).norm(), 1e-12 * P.norm());
}

TEST(NeoHookean, RigidRotationGivesZeroForce) {
  const meshing::TetMesh mesh = jittered_box(3, 9);
  auto material = prostasim::testing::make_material(75.0, 0.495);
  material.law = ElementFormulation::neo_hookean;
  ElasticBody body(mesh, {{1, material}});
  const Eigen::Matrix3d R = Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  Eigen::VectorXd u(body.dof_count());
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n)
    u.segment<3>(3 * n) = (R - Eigen::Matrix3d::Identity()) * mesh.nodes[n] + Eigen::Vector3d(1, -2, 3);
  Eigen::VectorXd f;
  ASSERT_TRUE(body.internal_force(u, f));
  // Scale: the force a 1 % strain would give on a node (mu * strain * element area ~ 0.25 * 25 mm^2).
  EXPECT_LT(f.cwiseAbs().maxCoeff(), 1e-9);
}

// At small strain the neo-Hookean force is the linear one plus O(strain^2): the relative
// difference falls linearly with the strain, and the tangent at rest is the linear stiffness.
TEST(NeoHookean, ReducesToLinearAtSmallStrain) {
  const meshing::TetMesh mesh = jittered_box(3, 4);
  auto linear_material = prostasim::testing::make_material(75.0, 0.495);
  auto nh_material = linear_material;
  nh_material.law = ElementFormulation::neo_hookean;
  ElasticBody linear(mesh, {{1, linear_material}});
  ElasticBody nh(mesh, {{1, nh_material}});
  EXPECT_TRUE(linear.is_linear());
  EXPECT_FALSE(nh.is_linear());
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(nh.dof_count());
  for (int k = 0; k < static_cast<int>(nh.active_tets().size()); ++k)
    ASSERT_LT((nh.element_stiffness(k, zero) - linear.element_rest_stiffness(k)).norm(),
              1e-12 * linear.element_rest_stiffness(k).norm());
  Eigen::Matrix3d G0;
  G0 << 0.3, -0.5, 0.2, 0.4, -0.1, 0.6, -0.2, 0.5, 0.25;
  std::vector<double> ratios;
  double previous = 0.0;
  for (double strain : {2e-2, 1e-2, 5e-3, 2.5e-3, 1.25e-3}) {
    Eigen::VectorXd u(nh.dof_count());
    for (std::size_t n = 0; n < mesh.nodes.size(); ++n) {
      const Eigen::Vector3d& X = mesh.nodes[n];
      // A non-homogeneous field, so interior forces are not zero.
      u.segment<3>(3 * n) = strain * (G0 * X + Eigen::Vector3d(std::sin(X.y() / 5), 0.3 * X.z() * X.x() / 20, 0.0));
    }
    Eigen::VectorXd f_lin, f_nh;
    linear.internal_force(u, f_lin);
    ASSERT_TRUE(nh.internal_force(u, f_nh));
    const double relative = (f_nh - f_lin).norm() / f_lin.norm();
    if (previous > 0.0) ratios.push_back(relative / previous);
    previous = relative;
  }
  EXPECT_LT(previous, 1e-2);
  for (double ratio : ratios) {
    EXPECT_GT(ratio, 0.45);
    EXPECT_LT(ratio, 0.55);
  }
}

}  // namespace
}  // namespace prostasim::fem
