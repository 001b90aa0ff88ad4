#pragma once
// CalculiX (ccx) as an independent peer: write a static C3D4 deck of our problem (linear, or
// geometrically nonlinear with neo-Hookean organs) and read the nodal displacements back. ccx node/element ids are our indices + 1; C3D4 node order
// matches ours (det[x1-x0, x2-x0, x3-x0] > 0).
#include <array>
#include <filesystem>
#include <map>
#include <string>
#include <optional>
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
// Penalty springs (NodeSpring, K symmetric positive semi-definite) become one SPRING1 element
// (node to ground) per positive eigenvalue of K, in the local dof of an *ORIENTATION whose axes
// are K's eigenvectors: K u exactly, with NLGEOM too (the directions stay fixed, as the model's
// springs do). Not SPRINGA to a far fixed node: in ccx's contact steps the first iteration of
// every step then moved spring nodes away from the contact by an amount that grew with the load
// and did not shrink with the increment (0.005 mm in the 2nd step to 0.29 mm in the 20th of a
// 5 mm push), and a hidden boundary penalty's first increment diverged at every size.
// InputError when a driven or output node belongs to no soft tetrahedron.
struct CalculixHistory {
  std::vector<int> fixed_nodes;
  std::vector<NodeSpring> springs;
  std::vector<int> driven_nodes;
  std::vector<int> driven_from_step;  // per driven node; empty: every node from the first step
  std::vector<std::vector<Eigen::Vector3d>> driven_displacement_mm;  // [step][driven node]
  std::vector<int> output_nodes;
};
void write_calculix_history_inp(const std::filesystem::path& path, const meshing::TetMesh& mesh,
                                const std::map<int, Material>& materials, const CalculixHistory& history,
                                const CalculixDeckOptions& options = {});

// A contact-loaded history (the twin's CalculiX truth with --truth-loading contact): a rigid body
// (quadratic wedges C3D15 whose face S2, nodes 4-5-6 and 10-12, is its contact surface, the
// normal out of the body)
// translated by `body_displacement_mm` per step (every body node prescribed: a rigid
// translation, whose total reaction RF over the body's nodes, set NBODY, is the force the body
// puts on the tissue), pressing tissue points in frictionless node-to-surface penalty contact
// (*CONTACT PAIR, TYPE=NODE TO SURFACE, *SURFACE BEHAVIOR, PRESSURE-OVERCLOSURE=LINEAR, no
// *FRICTION). Each tissue point is a node of its own tied to its tissue nodes by *EQUATION
// (u_point = sum of weight x u_node, exact with NLGEOM too: the point keeps its barycentric
// place), so points on edges and inside triangles take part as the vertices do. The slave
// surface is made of `slave_facets`: triangles of points, each the face S1 of a C3D4 with a
// negligible stiffness (1e-6 kPa) whose fourth node is a tissue node behind it; they give every
// point its share of the surface area, which ccx needs (a contact spring is generated within a
// clearance of 1e-3 sqrt(area) and is penalty x area stiff; a point without area gets springs
// only once it penetrates, and they come and go between iterations). Fixed nodes and springs as
// in CalculixHistory; every increment prints U of the output nodes (NOUT) and of the contact
// points (NPOINT, in slave_points' order) and RF of NBODY. Steps are NLGEOM whenever an organ is
// neo-Hookean; the linear law is geometrically linear in the tissue with contact on the
// deformed positions (ccx's contact springs use the current coordinates).
struct CalculixContactPoint {
  std::vector<int> nodes;
  std::vector<double> weights;  // sum 1
  // The point's reference position when it is not sum of weight x node (a contact point on a
  // curved interpolation of the surface, contact::SurfaceShape::curved); it still moves with
  // sum of weight x u_node.
  std::optional<Eigen::Vector3d> position_mm;
};
struct CalculixSlaveFacet {
  std::array<int, 3> points{};  // indices into slave_points
  int behind_node = -1;         // a tissue node on the tissue side of the facet
};
struct CalculixContactHistory {
  std::vector<int> fixed_nodes;
  std::vector<NodeSpring> springs;
  std::vector<Eigen::Vector3d> body_nodes_mm;
  std::vector<std::array<int, 15>> body_wedges;  // indices into body_nodes_mm
  std::vector<Eigen::Vector3d> body_displacement_mm;  // [step], from the reference position
  std::vector<CalculixContactPoint> slave_points;
  std::vector<CalculixSlaveFacet> slave_facets;
  double penalty_kpa_per_mm = 1e9;  // K: contact pressure per overclosure (mN/mm^2 per mm)
  double tension_kpa = 1e-3;        // ccx's sigma_inf: the pull at small positive clearances
  // ccx's c0: a point within clearance c0 sqrt(its area) of the body gets a contact spring (with
  // no force while it does not touch). About 1 keeps the springs of the points near the body
  // from coming and going between iterations (ccx's default 1e-3 lets them).
  double spring_clearance_factor = 1.0;
  // SMALL SLIDING: each point keeps the body face it was paired with at the start of an
  // increment (the face's plane beyond its edges); without it ccx pairs again every iteration,
  // and on a finely faceted body the pairs and the Newton iterations need not settle.
  bool small_sliding = true;
  // ccx's field criteria for these steps (*CONTROLS, FIELD: R_n and C_n; options.residual_tolerance
  // is not used here).
  double residual_tolerance = 1e-5;
  double correction_tolerance = 1e-4;
  std::vector<int> output_nodes;
};
// The contact points' ccx node numbers: first, first + 1, ... (after the mesh's).
struct CalculixPointIds {
  long first = 0;
  int count = 0;
};
CalculixPointIds write_calculix_contact_history_inp(const std::filesystem::path& path, const meshing::TetMesh& mesh,
                                                    const std::map<int, Material>& materials,
                                                    const CalculixContactHistory& history,
                                                    const CalculixDeckOptions& options = {});

// The answer at the end of each step of such a deck (step k ends at total time k).
struct CalculixStepOutput {
  double time = 0.0;
  std::vector<Eigen::Vector3d> displacement_mm;  // per output node, in the history's order
  Eigen::Vector3d total_reaction_mN = Eigen::Vector3d::Zero();  // on the driven nodes (NDRIVEN) or the body (NBODY)
  std::vector<Eigen::Vector3d> point_displacement_mm;  // contact decks: per contact point (NPOINT)
};
// InputError naming the file when a step's end is missing (ccx stopped before it).
// A contact deck's answer: read with its contact points (points.count > 0) and the body's force.
std::vector<CalculixStepOutput> read_calculix_history_dat(const std::filesystem::path& path,
                                                          const std::vector<int>& output_nodes, int steps,
                                                          const CalculixPointIds& points = {});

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
