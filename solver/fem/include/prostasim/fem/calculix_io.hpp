#pragma once
// CalculiX (ccx) as an independent peer: write a static C3D4 deck of our problem (linear, or
// geometrically nonlinear with neo-Hookean organs) and read the nodal displacements back. ccx node/element ids are our indices + 1; C3D4 node order
// matches ours (det[x1-x0, x2-x0, x3-x0] > 0).
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "prostasim/fem/dirichlet_boundary.hpp"
#include "prostasim/fem/elastic_body.hpp"
#include "prostasim/fem/material.hpp"
#include "prostasim/meshing/tet_mesh.hpp"

namespace prostasim::fem {

// Tetrahedra of organs without a material (rigid organs) are left out; their nodes must be in
// boundary.fixed_nodes. Node coordinates and values are written with 17 significant digits.
// Output requests: *NODE PRINT U (the .dat) and *NODE FILE U (the .frd).
struct CalculixDeckOptions {
  // Law of materials that name none (Material::law). A neo-Hookean organ is written as
  // *HYPERELASTIC, NEO HOOKE with C10 = mu / 2 and D1 = 2 / K; a linear one as *ELASTIC.
  // Corotational has no CalculiX counterpart (InputError).
  ElementFormulation default_law = ElementFormulation::linear;
  // NLGEOM (total Lagrangian in ccx); on whenever an organ is neo-Hookean.
  bool nlgeom = false;
  int increments = 10;  // NLGEOM: fixed increments of the prescribed displacements
  // NLGEOM: ccx's residual and correction criteria (*CONTROLS, FIELD; defaults 0.005 and 0.01)
  // tightened so that its answer is converged well below the comparison tolerance.
  double residual_tolerance = 1e-9;
};
void write_calculix_static_inp(const std::filesystem::path& path, const meshing::TetMesh& mesh,
                               const std::map<int, Material>& materials,
                               const DirichletBoundary& boundary, const CalculixDeckOptions& options = {});

// A displacement history (the twin's CalculiX truth): one *STEP per entry of
// driven_displacement_mm, each ramping the driven nodes from the previous step's values to its
// own (the first from zero), the fixed nodes held at zero throughout. A driven node with
// driven_from_step s (empty: 0 for all) is free before step s and prescribed from it on (ccx
// ramps a new constraint from the node's current displacement). NLGEOM steps (whenever an
// organ is neo-Hookean) start with increments 1 / options.increments and may cut back (ccx's
// automatic incrementation, deterministic for one deck). Every increment prints U of the output
// nodes (set NOUT) and the total reaction force RF of the driven nodes (set NDRIVEN).
// Penalty springs (NodeSpring, K symmetric positive semi-definite) become one SPRINGA element
// per positive eigenvalue of K, from the node to a fixed node spring_length_mm away along that
// eigenvector: K u exactly in the linear deck, and with NLGEOM up to the rotation of the spring
// (|u| / length, 1e-3 at 10 mm). InputError when a driven or output node belongs to no soft
// tetrahedron.
struct CalculixHistory {
  std::vector<int> fixed_nodes;
  std::vector<NodeSpring> springs;
  double spring_length_mm = 1e4;
  std::vector<int> driven_nodes;
  std::vector<int> driven_from_step;  // per driven node; empty: every node from the first step
  std::vector<std::vector<Eigen::Vector3d>> driven_displacement_mm;  // [step][driven node]
  std::vector<int> output_nodes;
};
void write_calculix_history_inp(const std::filesystem::path& path, const meshing::TetMesh& mesh,
                                const std::map<int, Material>& materials, const CalculixHistory& history,
                                const CalculixDeckOptions& options = {});

// The answer at the end of each step of such a deck (step k ends at total time k).
struct CalculixStepOutput {
  double time = 0.0;
  std::vector<Eigen::Vector3d> displacement_mm;  // per output node, in the history's order
  Eigen::Vector3d total_reaction_mN = Eigen::Vector3d::Zero();  // on the driven nodes
};
// InputError naming the file when a step's end is missing (ccx stopped before it).
std::vector<CalculixStepOutput> read_calculix_history_dat(const std::filesystem::path& path,
                                                          const std::vector<int>& output_nodes, int steps);

// Reads the displacement block of a .dat file (ccx prints about 7 significant digits) into a
// full vector (3 per node, zero for nodes ccx did not print). Throws InputError when absent.
Eigen::VectorXd read_calculix_dat_displacements(const std::filesystem::path& path, int node_count);

// Runs `ccx -i <stem>` in the deck's folder; returns the process exit status and the seconds.
struct CalculixRun {
  int exit_code = -1;
  double seconds = 0.0;
  std::filesystem::path log;
};
// threads > 0 sets ccx's OpenMP and equation-solver thread counts (1: the same bytes every run).
CalculixRun run_calculix(const std::filesystem::path& inp_path, int threads = 0);

}  // namespace prostasim::fem
