// The neo-Hookean law on the phantom: the static problem of the CalculiX peer check (bones fixed,
// a rectal-lumen patch pushed towards the prostate) at 5 and 10 mm, solved by our Newton and by
// CalculiX (C3D4, *HYPERELASTIC NEO HOOKE, NLGEOM), with the relative L2 difference and where our
// time goes (element loop, assembly, factorisation, back-solve per Newton iteration).
//   build/bench/neo_hookean_phantom --model case/model.json [--push-mm 5 --push-mm 10] [--load-steps 5]
//       [--no-ccx]

#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <unistd.h>

#include "prostasim/fem/calculix_io.hpp"
#include "prostasim/fem/model.hpp"
#include "prostasim/fem/patch_push.hpp"
#include "prostasim/fem/static_solver.hpp"
#include "prostasim/fem/system_assembler.hpp"
#include "prostasim/pipeline/timing.hpp"

using namespace prostasim;
using namespace prostasim::fem;

namespace {

std::map<int, Material> with_law(std::map<int, Material> materials, ElementFormulation law) {
  for (auto& [organ, m] : materials) m.law = law;
  return materials;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Neo-Hookean static solve on the phantom against CalculiX"};
  std::string model_path;
  std::vector<double> pushes{5.0, 10.0};
  int load_steps = 5, increments = 10;
  bool no_ccx = false;
  app.add_option("--model", model_path, "model.json from prostasim-materials")->required();
  app.add_option("--push-mm", pushes, "patch travel(s), mm");
  app.add_option("--load-steps", load_steps, "our load steps");
  app.add_option("--ccx-increments", increments, "CalculiX fixed increments");
  app.add_flag("--no-ccx", no_ccx, "skip CalculiX");
  CLI11_PARSE(app, argc, argv);

  const LoadedModel loaded = load_model(model_path);
  const auto linear_materials = with_law(loaded.model.materials_by_id(), ElementFormulation::linear);
  const auto nh_materials = with_law(loaded.model.materials_by_id(), ElementFormulation::neo_hookean);
  ElasticBody linear(loaded.mesh, linear_materials, loaded.model.rigid_organ_ids());
  ElasticBody nh(loaded.mesh, nh_materials, loaded.model.rigid_organ_ids());
  std::cout << fmt::format("model {}: {} nodes, {} tets ({} soft)\n", model_path, loaded.mesh.nodes.size(),
                           loaded.mesh.tets.size(), nh.active_tets().size());

  // Per-iteration costs at a deformed state (the 5 mm linear answer).
  {
    const PatchPush push = make_patch_push(loaded, "rectal_lumen", "prostate", 11.5, 5.0);
    const StaticResult lin = solve_static(linear, push.boundary, {});
    const DofMap dofs = push.boundary.make_dof_map(nh.node_count());
    SystemAssembler assembler(nh, dofs);
    SparseMatrix K = assembler.make_matrix();
    Eigen::VectorXd f;
    const int repeats = 5;
    double t0 = pipeline::process_cpu_seconds();
    for (int r = 0; r < repeats; ++r) nh.internal_force(lin.displacement_mm, f);
    const double force_s = (pipeline::process_cpu_seconds() - t0) / repeats;
    t0 = pipeline::process_cpu_seconds();
    for (int r = 0; r < repeats; ++r) linear.internal_force(lin.displacement_mm, f);
    const double linear_force_s = (pipeline::process_cpu_seconds() - t0) / repeats;
    t0 = pipeline::process_cpu_seconds();
    for (int r = 0; r < repeats; ++r) assembler.assemble_stiffness(lin.displacement_mm, K);
    const double assembly_s = (pipeline::process_cpu_seconds() - t0) / repeats;
    auto factor = make_sparse_cholesky({});
    factor->factorise(K);  // analysis + first numeric factorisation
    t0 = pipeline::process_cpu_seconds();
    for (int r = 0; r < repeats; ++r) factor->factorise(K);
    const double factor_s = (pipeline::process_cpu_seconds() - t0) / repeats;
    Eigen::VectorXd x;
    t0 = pipeline::process_cpu_seconds();
    for (int r = 0; r < repeats; ++r) factor->solve(dofs.restrict_to_free(f), x);
    const double solve_s = (pipeline::process_cpu_seconds() - t0) / repeats;
    std::cout << fmt::format("per Newton iteration (CPU s): neo-Hookean force {:.4f} (linear K u {:.4f}), tangent "
                             "assembly {:.4f}, refactorisation {:.4f}, back-solve {:.4f}\n",
                             force_s, linear_force_s, assembly_s, factor_s, solve_s);
  }

  for (double push_mm : pushes) {
    const PatchPush push = make_patch_push(loaded, "rectal_lumen", "prostate", 11.5, push_mm);
    double t0 = pipeline::process_cpu_seconds();
    pipeline::Stopwatch wall;
    const StaticResult lin = solve_static(linear, push.boundary, {});
    const double linear_cpu = pipeline::process_cpu_seconds() - t0, linear_wall = wall.seconds();
    StaticOptions options;
    options.load_steps = load_steps;
    t0 = pipeline::process_cpu_seconds();
    wall = pipeline::Stopwatch();
    const StaticResult ours = solve_static(nh, push.boundary, {}, options);
    const double nh_cpu = pipeline::process_cpu_seconds() - t0, nh_wall = wall.seconds();
    if (!ours.summary.ok()) {
      std::cout << fmt::format("push {} mm: neo-Hookean solve failed: {}\n", push_mm, ours.summary.message);
      continue;
    }
    std::cout << fmt::format("push {} mm ({} patch nodes): linear {:.2f} s CPU ({:.2f} s wall); neo-Hookean {:.2f} s "
                             "CPU ({:.2f} s wall, ratio {:.1f} CPU), {} load steps, {}\n",
                             push_mm, push.patch_nodes, linear_cpu, linear_wall, nh_cpu, nh_wall,
                             nh_cpu / linear_cpu, load_steps, ours.summary.message);
    const double gap = (ours.displacement_mm - lin.displacement_mm).norm() / ours.displacement_mm.norm();
    const Eigen::Vector3d reaction_nh = [&] {
      Eigen::Vector3d s = Eigen::Vector3d::Zero();
      for (const auto& [n, v] : push.boundary.prescribed) s += ours.reaction_force_mN.segment<3>(3 * n);
      return s;
    }();
    Eigen::Vector3d reaction_lin = Eigen::Vector3d::Zero();
    for (const auto& [n, v] : push.boundary.prescribed) reaction_lin += lin.reaction_force_mN.segment<3>(3 * n);
    std::cout << fmt::format("  patch force along the push: linear {:.1f} mN, neo-Hookean {:.1f} mN; displacement "
                             "difference linear vs neo-Hookean (relative L2) {:.3g}\n",
                             reaction_lin.dot(push.direction), reaction_nh.dot(push.direction), gap);
    if (no_ccx) continue;
    const auto dir = std::filesystem::temp_directory_path() /
                     fmt::format("prostasim_nh_phantom_{}_{}", push_mm, ::getpid());
    std::filesystem::create_directories(dir);
    CalculixDeckOptions deck;
    deck.increments = increments;
    write_calculix_static_inp(dir / "phantom.inp", loaded.mesh, nh_materials, push.boundary, deck);
    const CalculixRun run = run_calculix(dir / "phantom.inp");
    if (run.exit_code != 0) {
      std::cout << fmt::format("  ccx failed (exit {}), see {}\n", run.exit_code, run.log.string());
      continue;
    }
    const Eigen::VectorXd peer = read_calculix_dat_displacements(dir / "phantom.dat", nh.node_count());
    std::cout << fmt::format("  CalculiX NLGEOM ({} increments): {:.1f} s wall; relative L2 ours vs ccx {:.3g}\n",
                             increments, run.seconds, (ours.displacement_mm - peer).norm() / peer.norm());
    std::filesystem::remove_all(dir);
  }
  return 0;
}
