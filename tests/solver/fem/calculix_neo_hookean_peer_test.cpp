// CalculiX (ccx 2.20, C3D4, *HYPERELASTIC NEO HOOKE, NLGEOM) as an independent peer of the
// neo-Hookean law and its Newton solve: a two-material box compressed and sheared by 5 and 10 mm.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <iostream>

#include <unistd.h>

#include "fem_test_meshes.hpp"
#include "prostasim/fem/calculix_io.hpp"
#include "prostasim/fem/static_solver.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::fem {
using namespace prostasim::fem;
namespace {

bool have_ccx() { return std::system("command -v ccx > /dev/null 2>&1") == 0; }

struct BoxCase {
  const char* name;
  Eigen::Vector3d top_displacement_mm;
};

class CalculixNeoHookeanBox : public ::testing::TestWithParam<BoxCase> {};

// 30 mm box, soft bottom half (10 kPa) under a stiffer top (75 kPa), nu 0.45; bottom fixed, the
// whole top face moved rigidly. At 10 mm compression the soft layer is compressed by ~40 %.
TEST_P(CalculixNeoHookeanBox, DisplacementsAgreeWithCalculix) {
  if (!have_ccx()) GTEST_SKIP() << "ccx not installed";
  const BoxCase c = GetParam();
  meshing::BoxMeshOptions o;
  o.nx = o.ny = o.nz = 5;
  o.size_mm = Eigen::Vector3d(30, 30, 30);
  o.jitter = 0.2;
  o.seed = 5;
  meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
  meshing::tag_tets_by_centroid(mesh, [](const Eigen::Vector3d& x) { return x.z() < 15 ? 1 : 2; },
                       {{1, "adipose"}, {2, "prostate"}});
  std::map<int, Material> materials{{1, prostasim::testing::make_material(10, 0.45)},
                                    {2, prostasim::testing::make_material(75, 0.45)}};
  for (auto& [organ, m] : materials) m.law = ElementFormulation::neo_hookean;
  ElasticBody body(mesh, materials);
  DirichletBoundary bc;
  bc.fixed_nodes = prostasim::testing::nodes_where(mesh, [](const Eigen::Vector3d& x) { return x.z() < 1e-9; });
  for (int n : prostasim::testing::nodes_where(mesh, [](const Eigen::Vector3d& x) { return x.z() > 30 - 1e-9; }))
    bc.prescribed.emplace_back(n, c.top_displacement_mm);
  StaticOptions options;
  options.load_steps = 5;
  const StaticResult ours = solve_static(body, bc, {}, options);
  ASSERT_TRUE(ours.summary.ok()) << ours.summary.message;

  const auto dir = std::filesystem::temp_directory_path() /
                   (std::string("prostasim_ccx_nh_") + c.name + "_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  CalculixDeckOptions deck;
  deck.increments = 10;
  write_calculix_static_inp(dir / "box.inp", mesh, materials, bc, deck);
  const CalculixRun run = run_calculix(dir / "box.inp");
  ASSERT_EQ(run.exit_code, 0) << "see " << run.log;
  const Eigen::VectorXd peer = read_calculix_dat_displacements(dir / "box.dat", body.node_count());
  const double relative_l2 = (ours.displacement_mm - peer).norm() / peer.norm();
  // How far the answer is from the linear one: the peer comparison must resolve the difference.
  ElasticBody linear(mesh, {{1, prostasim::testing::make_material(10, 0.45)}, {2, prostasim::testing::make_material(75, 0.45)}});
  const StaticResult lin = solve_static(linear, bc, {});
  ASSERT_TRUE(lin.summary.ok());
  const double nonlinearity = (lin.displacement_mm - peer).norm() / peer.norm();
  std::cout << c.name << ": " << mesh.tets.size() << " tets, relative L2 to ccx " << relative_l2
            << " (linear vs ccx " << nonlinearity << "); ours " << ours.summary.seconds << " s, "
            << ours.summary.iterations << " Newton iterations, " << ours.step_halvings << " halvings; ccx "
            << run.seconds << " s\n";
  EXPECT_LT(relative_l2, 1e-4);
  EXPECT_GT(nonlinearity, 100 * relative_l2);
  std::filesystem::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(CompressionAndShear, CalculixNeoHookeanBox,
                         ::testing::Values(BoxCase{"compress5mm", Eigen::Vector3d(0, 0, -5)},
                                           BoxCase{"compress10mm", Eigen::Vector3d(0, 0, -10)},
                                           BoxCase{"shear5mm", Eigen::Vector3d(5, 0, 0)},
                                           BoxCase{"shear10mm", Eigen::Vector3d(10, 0, 0)}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(CalculixDeck, CorotationalOrganIsRefused) {
  meshing::BoxMeshOptions o;
  o.nx = o.ny = o.nz = 1;
  const meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
  auto m = prostasim::testing::make_material(10, 0.45);
  m.law = ElementFormulation::corotational;
  const auto path = std::filesystem::temp_directory_path() / ("prostasim_corot_" + std::to_string(::getpid()) + ".inp");
  EXPECT_THROW(write_calculix_static_inp(path, mesh, {{1, m}}, {}), pipeline::InputError);
  EXPECT_FALSE(std::filesystem::exists(path));
}

}  // namespace
}  // namespace prostasim::fem
