#include "prostasim/solver/condensed_tissue.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/stage.hpp"

namespace prostasim {

CondensedTissue::CondensedTissue(const ElasticBody& body, const std::vector<int>& fixed_nodes,
                                 CondensedTissueOptions options)
    : body_(&body), dofs_(DofMap::from_constrained_nodes(body.node_count(), fixed_nodes)),
      options_(options) {
  PROSTASIM_CHECK(body.is_linear(), UsageError,
                  "the quasi-static and condensed modes need the linear formulation (use --mode "
                  "dynamic for corotational)");
  PROSTASIM_CHECK(options.time_step_s > 0.0, UsageError, "time step must be positive");
}

CondensedTissue::~CondensedTissue() = default;

void CondensedTissue::declare_nodes(const std::vector<int>& constraint_nodes,
                                    const std::vector<int>& observed_nodes) {
  declared_ = constraint_nodes;
  declared_.insert(declared_.end(), observed_nodes.begin(), observed_nodes.end());
  std::sort(declared_.begin(), declared_.end());
  declared_.erase(std::unique(declared_.begin(), declared_.end()), declared_.end());
}

SolveSummary CondensedTissue::initialize() {
  Stopwatch clock;
  if (factor_) {
    // After reset(): the body is unchanged, so the factor and the responses still hold.
    Stopwatch response;
    timings_.response_columns += cache_->ensure(declared_);
    timings_.response_s += response.seconds();
    grow_state();
    timings_.initialize_s += clock.seconds();
    SolveSummary s;
    s.seconds = clock.seconds();
    s.message = fmt::format("static compliance of {} nodes (reused)", cache_->size());
    return s;
  }
  SystemAssembler assembler(*body_, dofs_);
  SparseMatrix K = assembler.make_matrix();
  assembler.assemble_stiffness(Eigen::VectorXd::Zero(body_->dof_count()), K);
  factor_ = make_sparse_cholesky(options_.cholesky);
  SolveSummary s = factor_->factorise(K);
  if (!s.ok()) {
    factor_.reset();
    return s;
  }
  ++factorisations_;
  cache_ = std::make_unique<NodeResponseCache>(*factor_, dofs_, false);
  Stopwatch response;
  timings_.response_columns += cache_->ensure(declared_);
  timings_.response_s += response.seconds();
  grow_state();
  timings_.initialize_s += clock.seconds();
  s.seconds = clock.seconds();
  s.message = fmt::format("static compliance of {} nodes", cache_->size());
  return s;
}

void CondensedTissue::grow_state() {
  const int n = 3 * cache_->size();
  const int old = static_cast<int>(force_.size());
  if (old == n) return;
  auto grow = [&](Eigen::VectorXd& v) {
    v.conservativeResize(n);
    v.tail(n - old).setZero();
  };
  grow(force_);
  grow(current_);
  grow(committed_);
  // A node added later has had no force on it, but the forces elsewhere moved it.
  const Eigen::MatrixXd& G = cache_->gathered();
  if (old > 0) {
    current_.tail(n - old) = G.block(old, 0, n - old, old) * force_.head(old);
    committed_.tail(n - old) = current_.tail(n - old);
  }
}

int CondensedTissue::slot_or_throw(int node) const {
  const int slot = cache_ ? cache_->slot(node) : -1;
  PROSTASIM_CHECK(slot >= 0, UsageError,
                  fmt::format("node {} was not declared to the {} tissue (only declared contact "
                              "and marker nodes are condensed)", node, name()));
  return slot;
}

SolveSummary CondensedTissue::predict() {
  // Equilibrium without contact forces: no motion. The previous forces stay as warm start in
  // the actors; the state restarts from them in correct().
  Stopwatch clock;
  force_.setZero();
  current_.setZero();
  timings_.predict_s += clock.seconds();
  SolveSummary s;
  s.message = "quasi-static free motion (none)";
  return s;
}

Eigen::Vector3d CondensedTissue::displacement(int node) const {
  return current_.segment<3>(3 * slot_or_throw(node));
}

Eigen::Vector3d CondensedTissue::committed_displacement(int node) const {
  return committed_.segment<3>(3 * slot_or_throw(node));
}

Eigen::MatrixXd CondensedTissue::compliance(const std::vector<TissueTerm>& terms, int rows) {
  const auto nodes = term_nodes(terms);
  if (options_.lazy_responses) {
    Stopwatch clock;
    const int added = cache_->ensure(nodes);
    timings_.response_columns += added;
    timings_.response_s += clock.seconds();
    if (added) grow_state();
  } else {
    for (int n : nodes) slot_or_throw(n);
  }
  Stopwatch clock;
  Eigen::MatrixXd W = cache_->compliance(terms, rows);
  timings_.compliance_s += clock.seconds();
  return W;
}

void CondensedTissue::correct(const std::vector<TissueTerm>& terms, const Eigen::VectorXd& lambda) {
  if (terms.empty()) return;
  Stopwatch clock;
  const Eigen::VectorXd f = cache_->slot_forces(terms, lambda);
  force_ += f;
  const Eigen::MatrixXd& G = cache_->gathered();
  // Only the columns of loaded slots: a few contact nodes of the hundreds condensed.
  for (int j = 0; j < f.size(); ++j)
    if (f[j] != 0.0) current_.noalias() += f[j] * G.col(j).head(current_.size());
  timings_.correct_s += clock.seconds();
}

void CondensedTissue::reset() {
  force_.setZero();
  current_.setZero();
  committed_.setZero();
  time_s_ = 0.0;
}

void CondensedTissue::commit() {
  committed_ = current_;
  time_s_ += options_.time_step_s;
}

Eigen::VectorXd CondensedTissue::full_displacement() {
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(dofs_.free_count());
  for (int i = 0; i < cache_->size(); ++i)
    for (int c = 0; c < 3; ++c) {
      const int f = dofs_.free_index(3 * cache_->nodes()[i] + c);
      if (f >= 0) rhs[f] = force_[3 * i + c];
    }
  Eigen::VectorXd x;
  const SolveSummary s = factor_->solve(rhs, x);
  PROSTASIM_CHECK(s.ok(), InternalError, "full-field back-solve failed: " + s.message);
  Eigen::VectorXd full = Eigen::VectorXd::Zero(body_->dof_count());
  dofs_.scatter_free(x, full);
  return full;
}

long long CondensedTissue::condensed_bytes() const {
  return cache_ ? static_cast<long long>(cache_->gathered().size()) * 8 : 0;
}

}  // namespace prostasim
