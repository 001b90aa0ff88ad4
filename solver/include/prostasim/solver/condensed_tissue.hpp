#pragma once
// Linear quasi-static tissue, condensed onto the nodes that matter: K is factorised once and
// the static response of every declared contact and marker node to unit forces at every
// declared contact node is computed up front (one multi-right-hand-side solve), so a step is a
// small dense problem: u_S = G_SS F_S at contact nodes, u_O = G_OS F_S at marker nodes, with
// F_S the contact forces. No full-size vector is touched per step; the full field is one
// back-solve when asked for (VTU output).
//
// Quasi-static means each step is an equilibrium: the free motion is no motion (no loads, bones
// fixed at zero) and the multipliers are the total contact forces, not increments.
// lazy_responses = true computes node responses when rows first use them (any node allowed:
// the "quasi-static" mode); false refuses undeclared nodes (the "condensed" mode, whose cost per
// step is fixed after initialize()).
#include <memory>

#include "prostasim/solver/scenario_tissue.hpp"
#include "prostasim/solver/system_assembler.hpp"

namespace prostasim {

struct CondensedTissueOptions {
  double time_step_s = 0.01;
  CholeskyOptions cholesky{CholeskyBackend::cholmod_supernodal, FillOrdering::metis, false};
  bool lazy_responses = false;
};

class CondensedTissue : public TissueBackend {
 public:
  // The body must be linear (throws UsageError otherwise).
  CondensedTissue(const ElasticBody& body, const std::vector<int>& fixed_nodes, CondensedTissueOptions options);
  ~CondensedTissue() override;
  std::string name() const override { return options_.lazy_responses ? "quasi-static" : "condensed"; }
  const TetMesh& mesh() const override { return body_->mesh(); }
  double time_s() const override { return time_s_; }
  double time_step_s() const override { return options_.time_step_s; }
  void declare_nodes(const std::vector<int>& constraint_nodes, const std::vector<int>& observed_nodes) override;
  SolveSummary initialize() override;
  SolveSummary predict() override;
  Eigen::Vector3d displacement(int node) const override;
  Eigen::Vector3d committed_displacement(int node) const override;
  bool is_fixed(int node) const override { return !dofs_.is_free(3 * node); }
  Eigen::MatrixXd compliance(const std::vector<TissueTerm>& terms, int rows) override;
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
  // Declared nodes in the condensed system (contact and marker nodes).
  int condensed_nodes() const { return cache_ ? cache_->size() : 0; }
  long long condensed_bytes() const;

 private:
  int slot_or_throw(int node) const;
  void grow_state();

  const ElasticBody* body_;
  DofMap dofs_;
  CondensedTissueOptions options_;
  std::unique_ptr<SparseCholesky> factor_;
  std::unique_ptr<NodeResponseCache> cache_;
  std::vector<int> declared_;
  Eigen::VectorXd force_;      // 3s: contact forces at cached slots (this step)
  Eigen::VectorXd current_;    // 3s: displacement of cached slots now
  Eigen::VectorXd committed_;  // 3s: at the start of the step
  double time_s_ = 0.0;
  int factorisations_ = 0;
  TissueTimings timings_;
};

}  // namespace prostasim
