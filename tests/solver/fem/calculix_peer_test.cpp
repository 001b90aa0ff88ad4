// CalculiX (ccx, C3D4) as an independent peer on the same linear static problem.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <unistd.h>

#include <Eigen/Geometry>

#include "fem_test_meshes.hpp"
#include "prostasim/fem/calculix_io.hpp"
#include "prostasim/fem/model.hpp"
#include "prostasim/fem/patch_push.hpp"
#include "prostasim/fem/static_solver.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::fem {
using namespace prostasim::fem;
namespace {

bool have_ccx() { return std::system("command -v ccx > /dev/null 2>&1") == 0; }

std::filesystem::path scratch_dir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("prostasim_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir;
}

// Multi-material box with a rigid corner organ: bottom face and rigid-organ nodes fixed, a patch
// of the top face pushed 5 mm down and 1 mm sideways.
TEST(CalculixPeer, MultiMaterialBoxAgreesToPrintedPrecision) {
  if (!have_ccx()) GTEST_SKIP() << "ccx not installed";
  meshing::BoxMeshOptions o;
  o.nx = o.ny = o.nz = 6;
  o.size_mm = Eigen::Vector3d(30, 30, 30);
  o.jitter = 0.2;
  o.seed = 3;
  meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
  meshing::tag_tets_by_centroid(
      mesh,
      [](const Eigen::Vector3d& c) {
        if (c.x() < 5 && c.y() < 5 && c.z() < 10) return 5;  // rigid
        if (c.z() < 10) return 1;
        if (c.z() < 20) return c.x() < 15 ? 2 : 3;
        return 4;
      },
      {{1, "adipose"}, {2, "prostate"}, {3, "bladder"}, {4, "rectal_wall"}, {5, "pubic_bone"}});
  std::map<int, Material> materials{{1, prostasim::testing::make_material(10, 0.495)},
                                    {2, prostasim::testing::make_material(75, 0.495)},
                                    {3, prostasim::testing::make_material(98, 0.495)},
                                    {4, prostasim::testing::make_material(172, 0.495)}};
  ElasticBody body(mesh, materials, {5});
  DirichletBoundary bc;
  bc.fixed_nodes = prostasim::testing::nodes_where(mesh, [](const Eigen::Vector3d& x) { return x.z() < 1e-9; });
  for (std::size_t t = 0; t < mesh.tets.size(); ++t)
    if (mesh.tet_organ[t] == 5) bc.fixed_nodes.insert(bc.fixed_nodes.end(), mesh.tets[t].begin(), mesh.tets[t].end());
  for (int n : prostasim::testing::nodes_where(mesh, [](const Eigen::Vector3d& x) {
         return x.z() > 30 - 1e-9 && std::abs(x.x() - 15) < 8 && std::abs(x.y() - 15) < 8; }))
    bc.prescribed.emplace_back(n, Eigen::Vector3d(1.0, 0.0, -5.0));
  ASSERT_GT(bc.prescribed.size(), 4u);

  const StaticResult ours = solve_static(body, bc, {});
  ASSERT_TRUE(ours.summary.ok()) << ours.summary.message;

  const auto dir = scratch_dir("ccx_box");
  const auto inp = dir / "box.inp";
  write_calculix_static_inp(inp, mesh, materials, bc);
  const CalculixRun run = run_calculix(inp);
  ASSERT_EQ(run.exit_code, 0) << "see " << run.log;
  const Eigen::VectorXd peer = read_calculix_dat_displacements(dir / "box.dat", body.node_count());
  const double relative_l2 = (ours.displacement_mm - peer).norm() / peer.norm();
  std::cout << "relative L2 difference to ccx: " << relative_l2 << " (ccx " << run.seconds << " s)\n";
  // ccx prints 7 significant digits in the .dat: the comparison floor is ~1e-7.
  EXPECT_LT(relative_l2, 1e-6);
  EXPECT_GT(peer.norm(), 1.0);
  std::filesystem::remove_all(dir);
}

// Penalty springs of any rank and with distinct eigenvalues (so a local dof given the wrong
// eigenvector shows), two on one node: ccx's SPRING1 elements in each node's *ORIENTATION must
// be K u, as the project's springs are, in a linear history deck.
TEST(CalculixPeer, SpringsOfEveryRankAgreeToPrintedPrecision) {
  if (!have_ccx()) GTEST_SKIP() << "ccx not installed";
  const double size = 30.0;
  const meshing::TetMesh mesh = prostasim::testing::jittered_cube_mesh(5, 5, size);
  const std::map<int, Material> materials = prostasim::testing::single_material(mesh.tet_organ.front(), 20, 0.45);
  const DirichletBoundary bc =
      prostasim::testing::bottom_fixed_top_patch_pushed(mesh, size, 8.0, Eigen::Vector3d(1.0, 0.5, -3.0));
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Vector3d normal = Eigen::Vector3d(1.0, 0.2, -0.1).normalized();
  Eigen::Matrix3d a;
  a << 3, 1, 0, 0, 2, 1, 1, 0, 4;
  const Eigen::Matrix3d rank2 = 40.0 * rotation * Eigen::Vector3d(1.0, 0.3, 0.0).asDiagonal() * rotation.transpose();
  const Eigen::Matrix3d rank1 = 25.0 * normal * normal.transpose();
  const Eigen::Matrix3d rank3 = 2.0 * a * a.transpose();
  std::vector<NodeSpring> springs;
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n) {
    const Eigen::Vector3d& x = mesh.nodes[n];
    if (x.z() < 1e-9) continue;
    if (x.x() < 1e-9) springs.push_back({static_cast<int>(n), rank2});
    if (x.x() > size - 1e-9) springs.push_back({static_cast<int>(n), rank1});
    if (x.y() < 1e-9) springs.push_back({static_cast<int>(n), rank3});  // the x = 0 edge: two springs
  }
  ASSERT_GT(springs.size(), 40u);

  const ElasticBody free_body(mesh, materials, {});
  ElasticBody body(mesh, materials, {});
  body.set_node_springs(springs);
  const StaticResult ours = solve_static(body, bc, {});
  const StaticResult without = solve_static(free_body, bc, {});
  ASSERT_TRUE(ours.summary.ok() && without.summary.ok()) << ours.summary.message;

  CalculixHistory history;
  history.fixed_nodes = bc.fixed_nodes;
  history.springs = springs;
  std::vector<Eigen::Vector3d> values;
  for (const auto& [n, u] : bc.prescribed) {
    history.driven_nodes.push_back(n);
    values.push_back(u);
  }
  history.driven_displacement_mm = {values};
  for (int n = 0; n < static_cast<int>(mesh.nodes.size()); ++n) history.output_nodes.push_back(n);
  const auto dir = scratch_dir("ccx_springs");
  write_calculix_history_inp(dir / "springs.inp", mesh, materials, history);
  const CalculixRun run = run_calculix(dir / "springs.inp", 1);
  ASSERT_EQ(run.exit_code, 0) << "see " << run.log;
  const std::vector<CalculixStepOutput> out = read_calculix_history_dat(dir / "springs.dat", history.output_nodes, 1);
  Eigen::VectorXd peer(3 * mesh.nodes.size());
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n) peer.segment<3>(3 * n) = out.at(0).displacement_mm[n];
  const double relative_l2 = (ours.displacement_mm - peer).norm() / peer.norm();
  const double spring_effect = (ours.displacement_mm - without.displacement_mm).norm() / peer.norm();
  std::cout << "relative L2 difference to ccx with springs: " << relative_l2 << "; the springs move the answer by "
            << spring_effect << "\n";
  EXPECT_LT(relative_l2, 1e-6);
  EXPECT_GT(spring_effect, 1e-2);
  std::filesystem::remove_all(dir);
}

// The problem on the phantom: bones fixed, Table 1 materials, a rectal-lumen patch pushed
// 5 mm towards the prostate. Needs a model made by the stages at test time: the smoke test
// tests/stages/materials_phantom.sh runs phantom -> mesh -> materials and then this test with
// PROSTASIM_PHANTOM_MODEL set; skipped otherwise.
TEST(CalculixPeer, PhantomBonesFixedRectalPatchPushed5mm) {
  const char* model_path = std::getenv("PROSTASIM_PHANTOM_MODEL");
  if (!model_path) GTEST_SKIP() << "PROSTASIM_PHANTOM_MODEL not set (see tests/stages/materials_phantom.sh)";
  if (!have_ccx()) GTEST_SKIP() << "ccx not installed";
  const LoadedModel loaded = load_model(model_path);
  const PatchPush push = make_patch_push(loaded, "rectal_lumen", "prostate", 11.5, 5.0);
  ASSERT_GT(push.patch_nodes, 3);
  ElasticBody body(loaded.mesh, loaded.model.materials_by_id(), loaded.model.rigid_organ_ids());
  const StaticResult ours = solve_static(body, push.boundary, {});
  ASSERT_TRUE(ours.summary.ok()) << ours.summary.message;
  const auto dir = scratch_dir("ccx_phantom");
  write_calculix_static_inp(dir / "phantom.inp", loaded.mesh, loaded.model.materials_by_id(), push.boundary);
  const CalculixRun run = run_calculix(dir / "phantom.inp");
  ASSERT_EQ(run.exit_code, 0) << "see " << run.log;
  const Eigen::VectorXd peer = read_calculix_dat_displacements(dir / "phantom.dat", body.node_count());
  const double relative_l2 = (ours.displacement_mm - peer).norm() / peer.norm();
  std::cout << "phantom: " << loaded.mesh.tets.size() << " tets, " << push.patch_nodes
            << " patch nodes, relative L2 difference to ccx " << relative_l2 << ", ours "
            << ours.summary.seconds << " s, ccx " << run.seconds << " s\n";
  EXPECT_LT(relative_l2, 1e-6);
  std::filesystem::remove_all(dir);
}

TEST(CalculixPeer, DatReaderRejectsFileWithoutDisplacements) {
  const auto dir = scratch_dir("ccx_bad");
  std::ofstream(dir / "empty.dat") << "nothing here\n";
  EXPECT_THROW(read_calculix_dat_displacements(dir / "empty.dat", 4), pipeline::InputError);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace prostasim::fem
