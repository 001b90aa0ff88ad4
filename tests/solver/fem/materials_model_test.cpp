// Materials, model file and boundary penalties.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "fem_test_meshes.hpp"
#include "scratch_dir.hpp"
#include "prostasim/fem/boundary_penalty.hpp"
#include "prostasim/fem/model.hpp"
#include "prostasim/fem/static_solver.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "test_paths.hpp"

namespace prostasim::fem {
using namespace prostasim::fem;
namespace {

TEST(Material, ShearWaveFormulaAndLame) {
  // c = 5 m/s, rho = 1000 kg/m^3, nu = 0.495: E = 2 * 1000 * 25 * 1.495 Pa = 74.75 kPa.
  EXPECT_NEAR(young_modulus_from_shear_wave_kpa(5.0, 1000.0, 0.495), 74.75, 1e-12);
  Material m = prostasim::testing::make_material(75.0, 0.495);
  EXPECT_NEAR(m.lame_mu_kpa(), 75.0 / 2.99, 1e-12);
  EXPECT_NEAR(m.lame_lambda_kpa(), 75.0 * 0.495 / (1.495 * 0.01), 1e-9);
  EXPECT_NEAR(m.density_kg_mm3(), 1e-6, 1e-20);
}

TEST(Material, BundledTableHasTheStudyValues) {
  const auto table = read_material_table(prostasim::testing::source_dir() / "data/materials.csv");
  EXPECT_EQ(table.at("rectal_wall").young_modulus_kpa, 172);
  EXPECT_EQ(table.at("bladder").young_modulus_kpa, 98);
  EXPECT_EQ(table.at("prostate").young_modulus_kpa, 75);
  EXPECT_EQ(table.at("adipose").young_modulus_kpa, 10);
  for (const auto& [name, m] : table) EXPECT_EQ(m.poisson_ratio, 0.495) << name;
}

TEST(Material, BadRowsNameFileAndLine) {
  const prostasim::testing::ScratchDir scratch("materials");
  const auto& dir = scratch.path();
  std::ofstream(dir / "bad.csv") << "organ,young_modulus_kpa,poisson_ratio,density_kg_m3\nprostate,abc,0.495,1000\n";
  try {
    read_material_table(dir / "bad.csv");
    FAIL();
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.csv:2"), std::string::npos) << e.what();
  }
  std::ofstream(dir / "nu.csv") << "organ,young_modulus_kpa,poisson_ratio,density_kg_m3\nprostate,75,0.5,1000\n";
  EXPECT_THROW(read_material_table(dir / "nu.csv"), pipeline::InputError);
  std::filesystem::remove_all(dir);
}

Model two_organ_model() {
  Model m;
  m.mesh = "mesh.msh";
  m.node_sets = "node_sets.json";
  OrganModel soft{1, "adipose", false, prostasim::testing::make_material(10, 0.495)};
  OrganModel bone{5, "pubic_bone", true, {}};
  m.organs = {soft, bone};
  m.fixed.rigid_organs = {"pubic_bone"};
  m.penalty.enabled = true;
  m.penalty.stiffness_per_area_kpa_per_mm = 0.25;
  m.element = ElementFormulation::corotational;
  m.mass = MassKind::consistent;
  m.rayleigh_alpha_per_s = 0.5;
  m.extra["effects"] = {{"gravity", true}};
  return m;
}

TEST(Model, JsonRoundTripKeepsEverythingAndUnknownKeys) {
  const prostasim::testing::ScratchDir scratch("model");
  const auto& dir = scratch.path();
  write_model(dir / "model.json", two_organ_model());
  const Model back = read_model(dir / "model.json");
  EXPECT_EQ(model_to_json(back), model_to_json(two_organ_model()));
  EXPECT_EQ(back.extra["effects"]["gravity"], true);
  EXPECT_EQ(back.element, ElementFormulation::corotational);
  EXPECT_EQ(back.find_organ("adipose")->material.young_modulus_kpa, 10);
  std::filesystem::remove_all(dir);
}

TEST(Model, ResolveFixesRigidOrganNodesAndRejectsMissingMaterial) {
  meshing::BoxMeshOptions o;
  o.size_mm = Eigen::Vector3d(10, 10, 10);
  o.nx = o.ny = o.nz = 2;
  meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
  meshing::tag_tets_by_centroid(mesh, [](const Eigen::Vector3d& c) { return c.z() < 5 ? 5 : 1; },
                       {{1, "adipose"}, {5, "pubic_bone"}});
  meshing::NodeSets sets;
  sets.sets["outer_boundary"] = prostasim::testing::box_boundary_nodes(mesh, Eigen::Vector3d::Zero(), Eigen::Vector3d::Constant(10));
  const LoadedModel loaded = resolve_model(two_organ_model(), mesh, sets, "test");
  EXPECT_EQ(loaded.fixed_nodes.size(), 18u);  // z = 0 and z = 5 layers of a 3x3x3 grid
  EXPECT_FALSE(loaded.springs.empty());
  Model missing = two_organ_model();
  missing.organs.pop_back();
  missing.fixed.rigid_organs.clear();
  try {
    resolve_model(missing, mesh, sets, "test");
    FAIL();
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("pubic_bone"), std::string::npos) << e.what();
  }
}

TEST(BoundaryPenalty, TangentialSpringsResistSlidingNotNormalMotion) {
  meshing::BoxMeshOptions o;
  o.size_mm = Eigen::Vector3d(10, 20, 30);
  o.nx = 2, o.ny = 3, o.nz = 4;
  o.jitter = 0.2;
  const meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
  const auto all = prostasim::testing::box_boundary_nodes(mesh, Eigen::Vector3d::Zero(), Eigen::Vector3d(10, 20, 30));
  const double k = 0.5;
  const auto springs = boundary_penalty_springs(mesh, all, k, PenaltyDirection::tangential);
  EXPECT_EQ(springs.size(), all.size());
  // Trace of k A (I - n n^T) is 2 k A: summed, twice k times the box surface area.
  double trace = 0.0;
  for (const auto& s : springs) trace += s.stiffness.trace();
  EXPECT_NEAR(trace, 2 * k * 2 * (10 * 20 + 20 * 30 + 10 * 30), 1e-9);
  // A node in the middle of the top face: no stiffness along z, k A along x and y.
  for (const auto& s : springs) {
    const Eigen::Vector3d& x = mesh.nodes[s.node];
    if (std::abs(x.z() - 30) < 1e-9 && x.x() > 1 && x.x() < 9 && x.y() > 1 && x.y() < 19) {
      EXPECT_LT((s.stiffness * Eigen::Vector3d::UnitZ()).norm(), 1e-12);
      EXPECT_GT(s.stiffness(0, 0), 0.0);
    }
  }
  // Springs alone hold an otherwise free body: under a uniform x load the static solve is well
  // posed and the spring forces balance the load exactly (the elastic forces sum to zero).
  ElasticBody body(mesh, prostasim::testing::single_material(1, 10.0, 0.45));
  body.set_node_springs(boundary_penalty_springs(mesh, all, k, PenaltyDirection::all));
  Eigen::VectorXd f = Eigen::VectorXd::Zero(body.dof_count());
  for (int n = 0; n < body.node_count(); ++n) f[3 * n] = 1.0;
  const StaticResult r = solve_static(body, {}, f);
  ASSERT_TRUE(r.summary.ok()) << r.summary.message;
  Eigen::Vector3d spring_force = Eigen::Vector3d::Zero();
  for (const auto& s : body.node_springs()) spring_force += s.stiffness * r.displacement_mm.segment<3>(3 * s.node);
  EXPECT_NEAR(spring_force.x(), body.node_count(), 1e-9 * body.node_count());
  EXPECT_NEAR(spring_force.y(), 0.0, 1e-9);
  EXPECT_NEAR(spring_force.z(), 0.0, 1e-9);
  // Without springs the same body is singular: a clear not-positive-definite status.
  ElasticBody free_body(mesh, prostasim::testing::single_material(1, 10.0, 0.45));
  EXPECT_EQ(solve_static(free_body, {}, f).summary.status, SolveStatus::not_positive_definite);
}

}  // namespace
}  // namespace prostasim::fem
