#pragma once
// Linear quasi-static tissue, condensed onto the nodes that matter: K is factorised once and a
// step is a small dense problem on the nodes the constraint rows load and read.
//
// Two node sets, both grown on first use (superposition of the linear model makes a late
// node's state exact):
//   loaded  nodes in the tissue terms of compliance() rows: their static responses
//           x_j = K^-1 e_j (full free-DOF columns, 3 per node) are solved for, all new nodes of
//           one compliance() call in one multi-right-hand-side solve;
//   tracked nodes whose displacement is read (displacement(), committed_displacement(), and all
//           loaded nodes): their rows of the loaded columns, R (3t x 3l), need no solve.
// A step: u_T = R F_L (F_L the contact forces of the loaded nodes), kept incrementally; the full
// field is the columns times F_L (no back-solve).
//
// Quasi-static means each step is an equilibrium: the free motion is no motion (no loads, bones
// fixed at zero) and the multipliers are the total contact forces, not increments.
// lazy_responses = true allows any node (the "quasi-static" mode); false refuses nodes that were
// not declared (the "condensed" mode). eager_responses = true solves every declared node in
// initialize() (the behaviour before responses were grown on demand; for comparisons: the
// results are the same to rounding, only the cost differs).
#include <memory>

#include "prostasim/fem/system_assembler.hpp"
#include "prostasim/scenario/scenario_tissue.hpp"

namespace prostasim::scenario {
namespace detail {
struct BlockEntry;
}

struct CondensedTissueOptions {
  double time_step_s = 0.01;
  fem::CholeskyOptions cholesky{fem::CholeskyBackend::cholmod_supernodal, fem::FillOrdering::metis, false};
  bool lazy_responses = false;
  bool eager_responses = false;
  // Without eager_responses, initialize() still solves the declared constraint nodes at once when
  // they need at most this many columns: the guide's reachable contact nodes (537 columns on the
  // phantom; an indentation touches 138 of their 179 nodes), and solving them up front moves the
  // back-solves out of the stepping into the setup. Above it the declared set is a search region
  // grown on demand: the needle's tube declares 1,551 columns of which an insertion uses 165 (all
  // of them up front took 25 s against 2-3 s grown on demand on the shared machine).
  long long prefetch_max_columns = 1024;
};

class CondensedTissue : public TissueBackend {
 public:
  // The body must be linear (throws UsageError otherwise).
  CondensedTissue(const fem::ElasticBody& body, const std::vector<int>& fixed_nodes, CondensedTissueOptions options);
  ~CondensedTissue() override;
  std::string name() const override { return options_.lazy_responses ? "quasi-static" : "condensed"; }
  const meshing::TetMesh& mesh() const override { return body_->mesh(); }
  double time_s() const override { return time_s_; }
  double time_step_s() const override { return options_.time_step_s; }
  void declare_nodes(const std::vector<int>& constraint_nodes, const std::vector<int>& observed_nodes) override;
  fem::SolveSummary initialize() override;
  fem::SolveSummary predict() override;
  // A node read for the first time is tracked from then on (no solve; see above).
  Eigen::Vector3d displacement(int node) const override;
  Eigen::Vector3d committed_displacement(int node) const override;
  bool is_fixed(int node) const override { return !dofs_.is_free(3 * node); }
  // Solves the responses of the terms' nodes not loaded yet (one multi-right-hand-side solve).
  Eigen::MatrixXd compliance(const std::vector<TissueTerm>& terms, int rows) override;
  // By columns from the loaded nodes' block: a column costs the rows times a term's entries.
  std::unique_ptr<contact::ComplianceColumns> compliance_columns(const std::vector<TissueTerm>& terms,
                                                                 int rows) override;
  void correct(const std::vector<TissueTerm>& terms, const Eigen::VectorXd& lambda) override;
  void commit() override;
  Eigen::VectorXd full_displacement() override;
  const TissueTimings& timings() const override { return timings_; }
  // Back to t = 0 with no forces and no displacement, keeping the factorisation and every cached
  // response, so a scenario can be rerun on the same body without condensing again (a later
  // initialize() only solves for nodes not cached yet). timings() stay cumulative.
  void reset();
  // Factorisations of K so far (1 after initialize(), also after reset() and a new initialize()).
  int factorisations() const { return factorisations_; }
  // Nodes with solved responses (loaded), nodes whose displacement is kept (tracked).
  int condensed_nodes() const { return static_cast<int>(loaded_.size()); }
  int tracked_nodes() const { return static_cast<int>(tracked_.size()); }
  // Bytes of the response columns and the tracked rows (allocated capacity).
  long long condensed_bytes() const;

 private:
  bool allowed(int node) const;
  void check_allowed(const std::vector<TissueTerm>& terms) const;  // UsageError naming the node
  // Tracked index of node (adds it; const because reading a displacement grows the cache).
  int track(int node) const;
  // Solves for the nodes not loaded yet; returns the columns added.
  int load(const std::vector<int>& nodes);
  // Loads the terms' nodes; per term, its entries (index in loaded_block_, weight * direction).
  std::vector<std::vector<detail::BlockEntry>> block_entries(const std::vector<TissueTerm>& terms);

  const fem::ElasticBody* body_;
  fem::DofMap dofs_;
  CondensedTissueOptions options_;
  std::unique_ptr<fem::SparseCholesky> factor_;
  std::vector<char> declared_;  // per node
  std::vector<int> prefetch_;   // declared constraint nodes
  double time_s_ = 0.0;
  int factorisations_ = 0;
  TissueTimings timings_;

  std::vector<int> load_slot_;  // per node: loaded index or -1
  std::vector<int> loaded_;
  std::vector<Eigen::MatrixXd> column_blocks_;  // free x 3m per solve, in loaded order
  Eigen::VectorXd force_;            // 3l: contact forces on loaded nodes (this step)
  Eigen::VectorXd committed_force_;  // 3l: at the start of the step
  // Reading a displacement tracks the node: logically const, the cache grows.
  mutable std::vector<int> track_slot_;  // per node: tracked index or -1
  mutable std::vector<int> tracked_;
  mutable Eigen::MatrixXd rows_;       // (capacity) x (capacity), top-left 3t x 3l valid
  mutable Eigen::VectorXd current_;    // 3t: displacement of tracked nodes now
  mutable Eigen::VectorXd committed_;  // 3t: at the start of the step
  Eigen::MatrixXd loaded_block_;  // 3l x 3l: the loaded nodes' rows of rows_
  // Work space of compliance(), kept between steps (hundreds of rows: megabytes a step).
  Eigen::MatrixXd work_responses_, work_by_term_, work_transposed_;
};

}  // namespace prostasim::scenario
