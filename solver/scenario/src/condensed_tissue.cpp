#include "prostasim/scenario/condensed_tissue.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/timing.hpp"
#include "term_compliance.hpp"

namespace prostasim::scenario {
namespace {

// Grows m to at least rows x cols keeping its top-left valid_rows x valid_cols block; doubling,
// so that growing a few nodes at a time does not copy the whole block each time.
void reserve(Eigen::MatrixXd& m, Eigen::Index rows, Eigen::Index cols, Eigen::Index valid_rows,
             Eigen::Index valid_cols) {
  if (m.rows() >= rows && m.cols() >= cols) return;
  const Eigen::Index r = m.rows() >= rows ? m.rows() : std::max(rows, 2 * m.rows());
  const Eigen::Index c = m.cols() >= cols ? m.cols() : std::max(cols, 2 * m.cols());
  Eigen::MatrixXd grown(r, c);
  grown.topLeftCorner(valid_rows, valid_cols) = m.topLeftCorner(valid_rows, valid_cols);
  m.swap(grown);
}

void grow_zero(Eigen::VectorXd& v, Eigen::Index n) {
  const Eigen::Index old = v.size();
  v.conservativeResize(n);
  v.tail(n - old).setZero();
}

}  // namespace

CondensedTissue::CondensedTissue(const fem::ElasticBody& body, const std::vector<int>& fixed_nodes,
                                 CondensedTissueOptions options)
    : body_(&body), dofs_(fem::DofMap::from_constrained_nodes(body.node_count(), fixed_nodes)),
      options_(options), declared_(static_cast<std::size_t>(body.node_count()), 0),
      load_slot_(static_cast<std::size_t>(body.node_count()), -1),
      track_slot_(static_cast<std::size_t>(body.node_count()), -1) {
  PROSTASIM_CHECK(body.is_linear(), pipeline::UsageError,
                  "the quasi-static and condensed modes need linear elements in every organ, and this "
                  "model has corotational or neo-Hookean ones (model.json \"element\" or an organ's "
                  "\"law\"): use --mode dynamic");
  PROSTASIM_CHECK(options.time_step_s > 0.0, pipeline::UsageError, "time step must be positive");
}

CondensedTissue::~CondensedTissue() = default;

void CondensedTissue::declare_nodes(const std::vector<int>& constraint_nodes,
                                    const std::vector<int>& observed_nodes) {
  std::fill(declared_.begin(), declared_.end(), 0);
  prefetch_ = constraint_nodes;
  for (const auto* list : {&constraint_nodes, &observed_nodes})
    for (int n : *list) {
      PROSTASIM_CHECK(n >= 0 && n < body_->node_count(), pipeline::InternalError,
                      fmt::format("declared node {} outside the mesh", n));
      declared_[n] = 1;
    }
}

fem::SolveSummary CondensedTissue::initialize() {
  pipeline::Stopwatch clock;
  fem::SolveSummary s;
  if (!factor_) {
    fem::SystemAssembler assembler(*body_, dofs_);
    fem::SparseMatrix K = assembler.make_matrix();
    assembler.assemble_stiffness(Eigen::VectorXd::Zero(body_->dof_count()), K);
    factor_ = fem::make_sparse_cholesky(options_.cholesky);
    s = factor_->factorise(K);
    if (!s.ok()) {
      factor_.reset();
      return s;
    }
    ++factorisations_;
  }
  // Otherwise after reset(): the body is unchanged, so the factor and the responses still hold.
  if (options_.eager_responses) {
    std::vector<int> nodes;
    for (int n = 0; n < body_->node_count(); ++n)
      if (declared_[n]) nodes.push_back(n);
    load(nodes);
  } else if (3 * static_cast<long long>(prefetch_.size()) <= options_.prefetch_max_columns) {
    // The actors' constraint nodes in one multi-right-hand-side solve, so that no step stalls on
    // a back-solve when a contact first touches a node (a haptic loop cannot wait for one).
    load(prefetch_);
  }
  timings_.initialize_s += clock.seconds();
  s.seconds = clock.seconds();
  s.message = fmt::format("static compliance of {} nodes ({})", condensed_nodes(),
                          options_.eager_responses ? "all declared" : "grown on first use");
  return s;
}

bool CondensedTissue::allowed(int node) const {
  return options_.lazy_responses || declared_[node] || load_slot_[node] >= 0 || track_slot_[node] >= 0;
}

void CondensedTissue::check_allowed(const std::vector<TissueTerm>& terms) const {
  for (const TissueTerm& t : terms)
    for (int a = 0; a < t.count; ++a) {
      const int n = t.nodes[a];
      PROSTASIM_CHECK(n >= 0 && n < body_->node_count() && allowed(n), pipeline::UsageError,
                      fmt::format("node {} was not declared to the {} tissue (only declared contact "
                                  "and marker nodes are condensed)", n, name()));
    }
}

int CondensedTissue::track(int node) const {
  PROSTASIM_CHECK(node >= 0 && node < body_->node_count(), pipeline::InternalError,
                  fmt::format("node {} outside the mesh", node));
  int t = track_slot_[node];
  if (t >= 0) return t;
  PROSTASIM_CHECK(allowed(node), pipeline::UsageError,
                  fmt::format("node {} was not declared to the {} tissue (only declared contact "
                              "and marker nodes are condensed)", node, name()));
  t = static_cast<int>(tracked_.size());
  const Eigen::Index l3 = 3 * static_cast<Eigen::Index>(loaded_.size());
  reserve(rows_, std::max<Eigen::Index>(3 * (t + 1), 192), std::max<Eigen::Index>(l3, 192), 3 * t, l3);
  // The node's rows of the loaded columns (K is symmetric: its response to their forces).
  for (int a = 0; a < 3; ++a) {
    const int f = dofs_.free_index(3 * node + a);
    if (f >= 0) {
      Eigen::Index offset = 0;
      for (const Eigen::MatrixXd& b : column_blocks_) {
        rows_.row(3 * t + a).segment(offset, b.cols()) = b.row(f);
        offset += b.cols();
      }
    } else {
      rows_.row(3 * t + a).head(l3).setZero();
    }
  }
  track_slot_[node] = t;
  tracked_.push_back(node);
  grow_zero(current_, 3 * (t + 1));
  grow_zero(committed_, 3 * (t + 1));
  // Superposition: the forces so far moved it, exactly.
  if (l3 > 0) {
    current_.segment<3>(3 * t) = rows_.block(3 * t, 0, 3, l3) * force_;
    committed_.segment<3>(3 * t) = rows_.block(3 * t, 0, 3, l3) * committed_force_;
  }
  return t;
}

int CondensedTissue::load(const std::vector<int>& requested) {
  std::vector<int> missing;
  for (int n : requested) {
    PROSTASIM_CHECK(n >= 0 && n < body_->node_count(), pipeline::InternalError,
                    fmt::format("constraint node {} outside the mesh", n));
    if (load_slot_[n] < 0 && std::find(missing.begin(), missing.end(), n) == missing.end())
      missing.push_back(n);
  }
  if (missing.empty()) return 0;
  pipeline::Stopwatch clock;
  const int m = static_cast<int>(missing.size());
  const int free = dofs_.free_count();
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(free, 3 * m);
  for (int k = 0; k < m; ++k)
    for (int c = 0; c < 3; ++c) {
      const int f = dofs_.free_index(3 * missing[k] + c);
      if (f >= 0) B(f, 3 * k + c) = 1.0;
    }
  Eigen::MatrixXd X;
  const fem::SolveSummary s = factor_->solve(B, X);
  PROSTASIM_CHECK(s.ok(), pipeline::InternalError, "constraint response back-solve failed: " + s.message);

  const Eigen::Index old3 = 3 * static_cast<Eigen::Index>(loaded_.size());
  const Eigen::Index new3 = old3 + 3 * m;
  for (int k = 0; k < m; ++k) {
    load_slot_[missing[k]] = static_cast<int>(loaded_.size());
    loaded_.push_back(missing[k]);
  }
  grow_zero(force_, new3);
  grow_zero(committed_force_, new3);
  // Rows of the new columns at the nodes tracked so far; then the new nodes are tracked too
  // (compliance() reads their rows).
  const Eigen::Index t3 = 3 * static_cast<Eigen::Index>(tracked_.size());
  reserve(rows_, std::max<Eigen::Index>(t3, 192), new3, t3, old3);
  for (std::size_t t = 0; t < tracked_.size(); ++t)
    for (int a = 0; a < 3; ++a) {
      const int f = dofs_.free_index(3 * tracked_[t] + a);
      if (f >= 0)
        rows_.row(3 * t + a).segment(old3, 3 * m) = X.row(f);
      else
        rows_.row(3 * t + a).segment(old3, 3 * m).setZero();
    }
  // Kept as solved (one block per solve): no capacity, no copies as the set grows.
  column_blocks_.push_back(std::move(X));
  for (int n : missing) track(n);
  // The loaded nodes' own rows, gathered (copies of rows_, so compliance() reads the same numbers).
  loaded_block_.resize(new3, new3);
  for (std::size_t k = 0; k < loaded_.size(); ++k)
    for (int a = 0; a < 3; ++a)
      loaded_block_.row(3 * k + a) = rows_.row(3 * track_slot_[loaded_[k]] + a).head(new3);
  timings_.response_columns += 3 * m;
  timings_.response_s += clock.seconds();
  return 3 * m;
}

fem::SolveSummary CondensedTissue::predict() {
  // Equilibrium without contact forces: no motion. The previous forces stay as warm start in
  // the actors; the state restarts from them in correct().
  pipeline::Stopwatch clock;
  force_.setZero();
  current_.setZero();
  timings_.predict_s += clock.seconds();
  fem::SolveSummary s;
  s.message = "quasi-static free motion (none)";
  return s;
}

Eigen::Vector3d CondensedTissue::displacement(int node) const { return current_.segment<3>(3 * track(node)); }

Eigen::Vector3d CondensedTissue::committed_displacement(int node) const {
  return committed_.segment<3>(3 * track(node));
}

std::vector<std::vector<detail::BlockEntry>> CondensedTissue::block_entries(const std::vector<TissueTerm>& terms) {
  check_allowed(terms);
  load(term_nodes(terms));
  // Per term, its entries in the loaded nodes' block (3 * loaded slot + component).
  std::vector<std::vector<detail::BlockEntry>> entries(terms.size());
  for (std::size_t t = 0; t < terms.size(); ++t)
    for (int a = 0; a < terms[t].count; ++a) {
      const int n = terms[t].nodes[a];
      for (int c = 0; c < 3; ++c) {
        const double v = terms[t].weights[a] * terms[t].direction[c];
        if (v != 0.0) entries[t].push_back({3 * load_slot_[n] + c, v});
      }
    }
  return entries;
}

Eigen::MatrixXd CondensedTissue::compliance(const std::vector<TissueTerm>& terms, int rows) {
  const auto entries = block_entries(terms);
  pipeline::Stopwatch clock;
  const Eigen::MatrixXd W = detail::term_compliance(loaded_block_, entries, terms, rows,
                                                    {work_responses_, work_by_term_, work_transposed_});
  timings_.compliance_s += clock.seconds();
  return W;
}

std::unique_ptr<contact::ComplianceColumns> CondensedTissue::compliance_columns(const std::vector<TissueTerm>& terms,
                                                                                int rows) {
  if (!one_term_per_row(terms, rows)) return nullptr;
  auto entries = block_entries(terms);
  return std::make_unique<detail::TermColumns>(loaded_block_, std::move(entries), timings_.compliance_s);
}

void CondensedTissue::correct(const std::vector<TissueTerm>& terms, const Eigen::VectorXd& lambda) {
  if (terms.empty()) return;
  check_allowed(terms);
  load(term_nodes(terms));  // none new after compliance() of the same terms
  pipeline::Stopwatch clock;
  Eigen::VectorXd f = Eigen::VectorXd::Zero(force_.size());
  for (const TissueTerm& t : terms)
    for (int a = 0; a < t.count; ++a) {
      const int slot = load_slot_[t.nodes[a]];
      for (int c = 0; c < 3; ++c) f[3 * slot + c] += t.weights[a] * t.direction[c] * lambda[t.row];
    }
  force_ += f;
  // Only the columns of loaded slots: a few contact nodes of the hundreds tracked.
  const Eigen::Index t3 = current_.size();
  for (Eigen::Index j = 0; j < f.size(); ++j)
    if (f[j] != 0.0) current_.noalias() += f[j] * rows_.col(j).head(t3);
  timings_.correct_s += clock.seconds();
}

void CondensedTissue::commit() {
  committed_ = current_;
  committed_force_ = force_;
  time_s_ += options_.time_step_s;
}

void CondensedTissue::reset() {
  force_.setZero();
  committed_force_.setZero();
  current_.setZero();
  committed_.setZero();
  time_s_ = 0.0;
}

Eigen::VectorXd CondensedTissue::full_displacement() {
  // The loaded columns are the whole field's response to the contact forces: no back-solve.
  Eigen::VectorXd x = Eigen::VectorXd::Zero(dofs_.free_count());
  Eigen::Index offset = 0;
  for (const Eigen::MatrixXd& b : column_blocks_) {
    x.noalias() += b * force_.segment(offset, b.cols());
    offset += b.cols();
  }
  Eigen::VectorXd full = Eigen::VectorXd::Zero(body_->dof_count());
  dofs_.scatter_free(x, full);
  return full;
}

long long CondensedTissue::condensed_bytes() const {
  long long n = static_cast<long long>(rows_.size());
  for (const Eigen::MatrixXd& b : column_blocks_) n += static_cast<long long>(b.size());
  return 8 * n;
}

}  // namespace prostasim::scenario
