#pragma once
// The tissue as a scenario sees it: one elastic body stepped in time, with constraint responses
// from its cached factor. Three backends share this interface:
//   DynamicTissue    implicit Euler (linear: one factorisation, one back-solve per step;
//                    corotational: Newton per step, constraint forces carried between steps)
//   CondensedTissue  linear quasi-static (condensed_tissue.hpp): the static response of the
//                    declared contact and marker nodes, so a step is a small dense problem
//
// A step: predict() (free motion to t + dt), then constraint rows query displacement() (the
// free motion) and committed_displacement() (the state at t), compliance() gives their block
// W_t = H_t A^-1 H_t^T, correct() adds A^-1 H_t^T lambda, commit() accepts the step.
#include <array>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "prostasim/contact/gauss_seidel.hpp"
#include "prostasim/fem/dirichlet_boundary.hpp"
#include "prostasim/fem/elastic_body.hpp"
#include "prostasim/fem/implicit_euler.hpp"
#include "prostasim/fem/solve_summary.hpp"
#include "prostasim/fem/task_pair.hpp"
#include "prostasim/meshing/tet_mesh.hpp"
#include "prostasim/scenario/constraint_rounds.hpp"

namespace prostasim::scenario {

// The tissue part of one constraint row: direction . sum_a weights[a] u(nodes[a]).
struct TissueTerm {
  int row = -1;
  std::array<int, 4> nodes{};
  std::array<double, 4> weights{};
  int count = 0;
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();
};

// Cumulative wall time (s) of the backend's work, for the step timing split.
struct TissueTimings {
  double initialize_s = 0.0;   // assembly and factorisation (and condensation)
  double predict_s = 0.0;      // free motion (the "solve")
  double response_s = 0.0;     // back-solves for new constraint nodes (A^-1 columns)
  double compliance_s = 0.0;   // forming W_t from cached responses
  double correct_s = 0.0;      // applying A^-1 H^T lambda
  int response_columns = 0;    // columns A^-1 e computed so far
  // Nonlinear (corotational) dynamic backend: Newton iterations summed over all steps
  // (prediction + equilibrium), the most in one step, and the worst final relative residual.
  int newton_iterations = 0;
  int max_step_newton_iterations = 0;
  double worst_newton_residual = 0.0;
  // Nonlinear dynamic backend: constraint rounds after the first (each one equilibrium Newton
  // at the step's forces, then a new constraint solve at that state), summed over all steps.
  int extra_constraint_rounds = 0;
};

class TissueBackend {
 public:
  virtual ~TissueBackend() = default;
  virtual std::string name() const = 0;
  virtual const meshing::TetMesh& mesh() const = 0;
  int node_count() const { return static_cast<int>(mesh().nodes.size()); }
  virtual double time_s() const = 0;
  virtual double time_step_s() const = 0;

  // Nodes that constraint rows may use and nodes whose displacement is read every step
  // (markers). Call before initialize(). The condensed backend only knows these nodes.
  virtual void declare_nodes(const std::vector<int>& constraint_nodes,
                             const std::vector<int>& observed_nodes) = 0;
  virtual fem::SolveSummary initialize() = 0;
  virtual fem::SolveSummary predict() = 0;
  // Displacement now (free motion after predict, corrected after correct); at t after commit.
  virtual Eigen::Vector3d displacement(int node) const = 0;
  // Displacement at the start of the step (t).
  virtual Eigen::Vector3d committed_displacement(int node) const = 0;
  // Where the actors linearise their constraints' geometry (closest points, normals): the state
  // at the start of the step, or, in a further constraint round of a nonlinear body, the
  // previous round's equilibrium (at t + dt, near where the step ends: a contact point sliding
  // along the guide's curved tip is then linearised where it is, not a step's travel back).
  virtual Eigen::Vector3d linearisation_displacement(int node) const { return committed_displacement(node); }
  virtual bool is_fixed(int node) const = 0;
  // W_t for rows 0..rows-1 (rows without a tissue term get zero rows and columns).
  virtual Eigen::MatrixXd compliance(const std::vector<TissueTerm>& terms, int rows) = 0;
  // The same W_t by columns on demand (for the Gauss-Seidel that reads only the columns of rows
  // that push), when the backend has them cheaper than whole and the terms are one per row
  // (term t is row t); nullptr: use compliance(). Valid until the next correct().
  virtual std::unique_ptr<contact::ComplianceColumns> compliance_columns(const std::vector<TissueTerm>&, int) {
    return nullptr;
  }
  virtual void correct(const std::vector<TissueTerm>& terms, const Eigen::VectorXd& lambda) = 0;
  // Backends whose correct() is a linearisation (nonlinear bodies): equilibrium with this step's
  // constraint forces, then the state the rows see returned to the linearised one (that
  // equilibrium minus the reference response to those forces), so a further round of rows,
  // compliance and correct() solves for the step's TOTAL forces again, now about the
  // equilibrated state. Returns false, doing nothing, when correct() is exact (linear bodies).
  // `rounds` says how the forces of the round are chosen from the rounds before
  // (constraint_rounds.hpp: the previous round's, or Aitken's relaxation of them).
  virtual bool begin_constraint_round(const ConstraintRoundOptions& /*rounds*/) { return false; }
  // After a further round's correct(): the largest displacement (mm) of a constraint node that
  // the round's change of the constraint forces makes through the reference response, i.e. the
  // linearised constraint violation of the previous round's equilibrium.
  virtual double constraint_round_change_mm() const { return 0.0; }
  virtual void commit() = 0;
  // All nodes (3 per node); may cost a back-solve (condensed).
  virtual Eigen::VectorXd full_displacement() = 0;
  virtual const TissueTimings& timings() const = 0;
};

// Columns of A^-1 for the three DOFs of cached nodes, solved in batches with the cached factor
// (free x 3s, optional: the dynamic correction needs them) and the gathered node-to-node blocks
// G (3s x 3s): G(3i + a, 3j + b) = displacement component a of node i per unit force component b
// at node j. Constrained DOFs have zero rows and columns.
class NodeResponseCache {
 public:
  NodeResponseCache(fem::SparseCholesky& factor, const fem::DofMap& dofs, bool keep_columns);
  // Solves for the nodes not cached yet (one multi-right-hand-side solve). Returns columns added.
  int ensure(const std::vector<int>& nodes);
  int slot(int node) const { return slot_of_node_[node]; }
  int size() const { return static_cast<int>(nodes_.size()); }
  const std::vector<int>& nodes() const { return nodes_; }
  // Top-left 3s x 3s block of the gathered matrix is valid.
  const Eigen::MatrixXd& gathered() const { return gathered_; }
  // Free-DOF columns (free x capacity), first 3 size() valid; empty unless keep_columns.
  const Eigen::MatrixXd& columns() const { return columns_; }

  // W for terms (all nodes cached).
  Eigen::MatrixXd compliance(const std::vector<TissueTerm>& terms, int rows) const;
  // The same W by columns on demand from the gathered block (all nodes cached, term t is row t);
  // `seconds` accumulates the time spent forming W. Valid while the cache does not grow.
  std::unique_ptr<contact::ComplianceColumns> compliance_columns(const std::vector<TissueTerm>& terms,
                                                                 double& seconds) const;
  // Force on cached node slots (3s) of multipliers lambda through the terms.
  Eigen::VectorXd slot_forces(const std::vector<TissueTerm>& terms, const Eigen::VectorXd& lambda) const;

 private:
  fem::SparseCholesky* factor_;
  const fem::DofMap* dofs_;
  bool keep_columns_;
  std::vector<int> slot_of_node_;
  std::vector<int> nodes_;
  Eigen::MatrixXd columns_;
  Eigen::MatrixXd gathered_;
};

struct DynamicTissueOptions {
  fem::ImplicitEulerOptions integrator;
};

// Implicit Euler on an elastic body with fixed nodes (bones) at zero displacement.
//
// Nonlinear (corotational) bodies: the contact force of the previous step is carried as an
// external load of the prediction, so the correction A0^-1 H^T lambda with the cached factor
// (the tangent of the reference state) only has to carry the step's force increment; the state
// the constraint rows see is the prediction minus A0^-1 (previous force), so rows and W stay
// those of the linear scheme (lambda is the step's total force). commit() then runs Newton with
// the step's constraint forces as loads, so every committed state is in equilibrium. That Newton
// moves the contact nodes off the rows' linearised solution (the reference tangent is not the
// current one), so the runner may first repeat the constraint round about the equilibrated state
// (begin_constraint_round) until the forces stop changing. Without the
// carried load the correction carried the whole contact load through the reference tangent each
// step, and the free-motion Newton had to relax the whole deformation and re-impose it: at
// 3.2-3.6 mm of guide travel on the phantom that inverted elements.
class DynamicTissue : public TissueBackend {
 public:
  DynamicTissue(const fem::ElasticBody& body, const std::vector<int>& fixed_nodes, DynamicTissueOptions options);
  ~DynamicTissue() override;
  std::string name() const override { return "dynamic"; }
  const meshing::TetMesh& mesh() const override { return body_->mesh(); }
  double time_s() const override { return euler_->time_s(); }
  double time_step_s() const override { return euler_->time_step_s(); }
  void declare_nodes(const std::vector<int>& constraint_nodes, const std::vector<int>& observed_nodes) override;
  fem::SolveSummary initialize() override;
  fem::SolveSummary predict() override;
  Eigen::Vector3d displacement(int node) const override {
    return euler_->displacement().segment<3>(3 * node);
  }
  Eigen::Vector3d committed_displacement(int node) const override {
    return committed_.segment<3>(3 * node);
  }
  Eigen::Vector3d linearisation_displacement(int node) const override {
    return round_equilibrium_.size() ? round_equilibrium_.segment<3>(3 * node) : committed_.segment<3>(3 * node);
  }
  bool is_fixed(int node) const override { return !dofs_.is_free(3 * node); }
  Eigen::MatrixXd compliance(const std::vector<TissueTerm>& terms, int rows) override;
  // By columns from the cached nodes' gathered block, as the condensed tissue does: most guide
  // rows stay open and their columns are never read.
  std::unique_ptr<contact::ComplianceColumns> compliance_columns(const std::vector<TissueTerm>& terms,
                                                                 int rows) override;
  void correct(const std::vector<TissueTerm>& terms, const Eigen::VectorXd& lambda) override;
  bool begin_constraint_round(const ConstraintRoundOptions& rounds) override;
  double constraint_round_change_mm() const override;
  void commit() override;
  Eigen::VectorXd full_displacement() override { return euler_->displacement(); }
  const TissueTimings& timings() const override { return timings_; }
  const fem::ImplicitEuler& integrator() const { return *euler_; }
  // Nonlinear bodies: the SolveSummary of the last commit's equilibrium iterations.
  const fem::SolveSummary& last_equilibrium() const { return last_equilibrium_; }

 private:
  Eigen::VectorXd slot_force_to_full(const Eigen::VectorXd& slot_force) const;
  Eigen::VectorXd slot_force_response(const Eigen::VectorXd& slot_force) const;  // free DOFs
  void record_newton(const fem::SolveSummary& s, int step_iterations);
  void equilibrate_with_step_forces();  // throws InternalError naming the step when it fails

  const fem::ElasticBody* body_;
  fem::DofMap dofs_;
  std::unique_ptr<fem::ImplicitEuler> euler_;
  std::unique_ptr<NodeResponseCache> cache_;
  // The corrections' column sums on both cores when the back-solves split (half the rows each).
  std::unique_ptr<fem::TaskPair> pair_;
  std::vector<int> prefetch_;
  Eigen::VectorXd committed_;
  Eigen::VectorXd zero_prescribed_;
  TissueTimings timings_;
  // Nonlinear bodies: constraint forces on cached node slots (3 per slot) of the previous step
  // (carried into the prediction) and of this step (sum of correct() calls).
  Eigen::VectorXd carried_slot_force_, step_slot_force_;
  int step_newton_iterations_ = 0;
  fem::SolveSummary last_equilibrium_;
  // The slot forces the current constraint round's state was linearised about (the carried
  // force in round 0, then what begin_constraint_round chose), to measure a round; the previous
  // round's fixed-point residual (its Gauss-Seidel forces minus those) and Aitken's factor.
  Eigen::VectorXd round_slot_force_, round_residual_;
  double round_omega_ = 1.0;
  // The previous further round's equilibrium (linearisation_displacement); empty in round 0.
  Eigen::VectorXd round_equilibrium_;
};

// Every node of a term must be cached; collects the distinct nodes of the terms.
std::vector<int> term_nodes(const std::vector<TissueTerm>& terms);
// Whether there are `rows` terms and term t is row t (what W by columns needs).
bool one_term_per_row(const std::vector<TissueTerm>& terms, int rows);

}  // namespace prostasim::scenario
