#include "prostasim/scenario/scenario_tissue.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/timing.hpp"
#include "term_compliance.hpp"

namespace prostasim::scenario {

std::vector<int> term_nodes(const std::vector<TissueTerm>& terms) {
  std::vector<int> nodes;
  for (const auto& t : terms)
    for (int a = 0; a < t.count; ++a) nodes.push_back(t.nodes[a]);
  std::sort(nodes.begin(), nodes.end());
  nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
  return nodes;
}

bool one_term_per_row(const std::vector<TissueTerm>& terms, int rows) {
  if (static_cast<int>(terms.size()) != rows) return false;
  for (std::size_t t = 0; t < terms.size(); ++t)
    if (terms[t].row != static_cast<int>(t)) return false;
  return true;
}

NodeResponseCache::NodeResponseCache(fem::SparseCholesky& factor, const fem::DofMap& dofs, bool keep_columns)
    : factor_(&factor), dofs_(&dofs), keep_columns_(keep_columns),
      slot_of_node_(static_cast<std::size_t>(dofs.node_count()), -1) {}

int NodeResponseCache::ensure(const std::vector<int>& requested) {
  std::vector<int> missing;
  for (int n : requested) {
    PROSTASIM_CHECK(n >= 0 && n < dofs_->node_count(), pipeline::InternalError,
                    fmt::format("constraint node {} outside the mesh", n));
    if (slot_of_node_[n] < 0) {
      slot_of_node_[n] = -2;  // mark to skip duplicates
      missing.push_back(n);
    }
  }
  if (missing.empty()) return 0;
  const int m = static_cast<int>(missing.size());
  const int free = dofs_->free_count();
  // Solved in batches of nodes: each batch's work space is reused, so the set-up touches little
  // fresh memory besides the columns (page faults and zeroing of fresh pages took a quarter of
  // the dynamic stage's set-up), and a batch of 129 columns is still BLAS-3 on the supernodes.
  // Unit right-hand sides (fem::SparseCholesky::solve_units): no dense B and no copies of it, and
  // the forward sweep skips the subtrees no node of the batch is in (on the phantom about half
  // of it); the columns are the same bytes as with a dense B.
  constexpr int batch_nodes = 43;
  std::vector<int> units(3 * static_cast<std::size_t>(m));
  for (int k = 0; k < m; ++k)
    for (int c = 0; c < 3; ++c) units[3 * k + c] = dofs_->free_index(3 * missing[k] + c);
  Eigen::MatrixXd X;
  const fem::SolveSummary s = factor_->solve_units(units, 3 * batch_nodes, X);
  PROSTASIM_CHECK(s.ok(), pipeline::InternalError, "constraint response back-solve failed: " + s.message);

  const int old = size();
  const int total = old + m;
  for (int k = 0; k < m; ++k) {
    slot_of_node_[missing[k]] = old + k;
    nodes_.push_back(missing[k]);
  }
  // Gathered blocks: rows of the new columns at every cached node's DOFs (A is symmetric, so
  // the transposed block fills the new rows).
  // Read column by column (the cached rows of one column of X stay in cache; row by row, as
  // before, every read missed: 2.6 M misses for the phantom's 537 nodes), then mirrored. The
  // values are those of the row-by-row fill: entry (p, q) of the new block is X at the larger
  // index's row and the smaller's column, A^-1 being symmetric only to rounding.
  Eigen::MatrixXd grown = Eigen::MatrixXd::Zero(3 * total, 3 * total);
  if (old > 0) grown.topLeftCorner(3 * old, 3 * old) = gathered_.topLeftCorner(3 * old, 3 * old);
  std::vector<int> cached_free(3 * static_cast<std::size_t>(total));
  for (int r = 0; r < 3 * total; ++r) cached_free[r] = dofs_->free_index(3 * nodes_[r / 3] + r % 3);
  for (int j = 0; j < 3 * m; ++j)
    for (int r = 0; r < 3 * total; ++r)
      if (cached_free[r] >= 0) grown(r, 3 * old + j) = X(cached_free[r], j);
  for (int q = 0; q < 3 * old; ++q)  // new rows of the old columns: the old rows of the new ones
    for (int p = 3 * old; p < 3 * total; ++p) grown(p, q) = grown(q, p);
  for (int q = 3 * old; q < 3 * total; ++q)  // the new block's upper triangle: its lower one
    for (int p = q + 1; p < 3 * total; ++p) grown(q, p) = grown(p, q);
  gathered_.swap(grown);
  if (keep_columns_ && old == 0) {
    // The first (usually the only) batch: the solution becomes the block, no 80 MB copy.
    columns_ = std::move(X);
  } else if (keep_columns_) {
    if (columns_.cols() < 3 * total) {
      // Capacity doubling: growing one node at a time must not copy the whole block each time.
      Eigen::MatrixXd wider(free, std::max(3 * total, 2 * static_cast<int>(columns_.cols())));
      wider.leftCols(3 * old) = columns_.leftCols(3 * old);
      columns_.swap(wider);
    }
    columns_.middleCols(3 * old, 3 * m) = X;
  }
  return 3 * m;
}

namespace {
// index: 3 * slot + component; value: weight * direction component (the W kernels' entry).
using SlotEntry = detail::BlockEntry;

std::vector<std::vector<SlotEntry>> slot_entries(const NodeResponseCache& cache,
                                                 const std::vector<TissueTerm>& terms) {
  std::vector<std::vector<SlotEntry>> out(terms.size());
  for (std::size_t t = 0; t < terms.size(); ++t) {
    // At most three entries a node: one allocation a term (growing by push_back took ~0.1 ms of
    // a dynamic step with ~470 terms).
    out[t].reserve(3 * static_cast<std::size_t>(terms[t].count));
    for (int a = 0; a < terms[t].count; ++a) {
      const int slot = cache.slot(terms[t].nodes[a]);
      PROSTASIM_CHECK(slot >= 0, pipeline::InternalError,
                      fmt::format("constraint node {} has no cached response", terms[t].nodes[a]));
      for (int c = 0; c < 3; ++c) {
        const double v = terms[t].weights[a] * terms[t].direction[c];
        if (v != 0.0) out[t].push_back({3 * static_cast<Eigen::Index>(slot) + c, v});
      }
    }
  }
  return out;
}
}  // namespace

Eigen::MatrixXd NodeResponseCache::compliance(const std::vector<TissueTerm>& terms, int rows) const {
  const auto entries = slot_entries(*this, terms);
  // G restricted to the slot indices the terms use, then W from it (see term_compliance.hpp).
  std::vector<int> used;
  for (const auto& e : entries)
    for (const auto& s : e) used.push_back(static_cast<int>(s.index));
  std::sort(used.begin(), used.end());
  used.erase(std::unique(used.begin(), used.end()), used.end());
  std::vector<int> local(gathered_.rows() > 0 ? gathered_.rows() : 1, -1);
  for (std::size_t k = 0; k < used.size(); ++k) local[used[k]] = static_cast<int>(k);
  const Eigen::Index u = static_cast<Eigen::Index>(used.size());
  Eigen::MatrixXd block(u, u);
  for (Eigen::Index l = 0; l < u; ++l)
    for (Eigen::Index k = 0; k < u; ++k) block(k, l) = gathered_(used[k], used[l]);
  std::vector<std::vector<detail::BlockEntry>> local_entries(entries.size());
  for (std::size_t t = 0; t < entries.size(); ++t)
    for (const auto& s : entries[t]) local_entries[t].push_back({local[s.index], s.value});
  Eigen::MatrixXd responses, by_term, transposed;
  return detail::term_compliance(block, local_entries, terms, rows, {responses, by_term, transposed});
}

std::unique_ptr<contact::ComplianceColumns> NodeResponseCache::compliance_columns(
    const std::vector<TissueTerm>& terms, double& seconds) const {
  return std::make_unique<detail::TermColumns>(gathered_, slot_entries(*this, terms), seconds);
}

Eigen::VectorXd NodeResponseCache::slot_forces(const std::vector<TissueTerm>& terms,
                                               const Eigen::VectorXd& lambda) const {
  // The entries of slot_entries() in its order, without building them (a second set a step).
  Eigen::VectorXd f = Eigen::VectorXd::Zero(3 * size());
  for (const TissueTerm& t : terms) {
    const double l = lambda[t.row];
    for (int a = 0; a < t.count; ++a) {
      const int s = slot(t.nodes[a]);
      PROSTASIM_CHECK(s >= 0, pipeline::InternalError, fmt::format("constraint node {} has no cached response", t.nodes[a]));
      for (int c = 0; c < 3; ++c) {
        const double v = t.weights[a] * t.direction[c];
        if (v != 0.0) f[3 * static_cast<Eigen::Index>(s) + c] += v * l;
      }
    }
  }
  return f;
}

DynamicTissue::DynamicTissue(const fem::ElasticBody& body, const std::vector<int>& fixed_nodes,
                             DynamicTissueOptions options)
    : body_(&body), dofs_(fem::DofMap::from_constrained_nodes(body.node_count(), fixed_nodes)) {
  // Why no residual per solve: it is one more full mat-vec a step (about a fifth of the step) and
  // nothing here reads it; the solver still refuses a non-finite solution.
  options.integrator.cholesky.compute_residual = false;
  euler_ = std::make_unique<fem::ImplicitEuler>(body, dofs_, options.integrator);
  const fem::CholeskyOptions& c = options.integrator.cholesky;
  pair_ = std::make_unique<fem::TaskPair>(c.split_solve ? c.split_threads : 1);
  committed_ = zero_prescribed_ = Eigen::VectorXd::Zero(body.dof_count());
}

DynamicTissue::~DynamicTissue() = default;

void DynamicTissue::declare_nodes(const std::vector<int>& constraint_nodes, const std::vector<int>&) {
  // Observed nodes need no response: the full field is at hand.
  prefetch_ = constraint_nodes;
}

fem::SolveSummary DynamicTissue::initialize() {
  pipeline::Stopwatch clock;
  fem::SolveSummary s = euler_->initialize();
  if (s.ok()) {
    cache_ = std::make_unique<NodeResponseCache>(euler_->factor(), dofs_, true);
    // One multi-right-hand-side solve for all declared contact nodes: solving them in the small
    // batches in which contacts appear costs several times more (BLAS-2 instead of BLAS-3).
    pipeline::Stopwatch response;
    timings_.response_columns += cache_->ensure(prefetch_);
    timings_.response_s += response.seconds();
  }
  timings_.initialize_s += clock.seconds();
  return s;
}

namespace {
// Slot vectors grow with the response cache: new slots start at zero force.
void zero_extend(Eigen::VectorXd& v, Eigen::Index size) {
  const Eigen::Index old = v.size();
  if (size <= old) return;
  v.conservativeResize(size);
  v.tail(size - old).setZero();
}
}  // namespace

Eigen::VectorXd DynamicTissue::slot_force_to_full(const Eigen::VectorXd& slot_force) const {
  Eigen::VectorXd full = Eigen::VectorXd::Zero(body_->dof_count());
  for (int i = 0; i < slot_force.size() / 3; ++i)
    full.segment<3>(3 * cache_->nodes()[i]) = slot_force.segment<3>(3 * i);
  return full;
}

Eigen::VectorXd DynamicTissue::slot_force_response(const Eigen::VectorXd& slot_force) const {
  Eigen::VectorXd delta = Eigen::VectorXd::Zero(dofs_.free_count());
  const Eigen::MatrixXd& C = cache_->columns();
  // Each half of the rows on its own core: every entry adds the same products in the same order
  // as on one, so the bytes are the same (reading the used columns, ~0.6 ms a step, is the cost).
  auto rows = [&](Eigen::Index first, Eigen::Index count) {
    auto part = delta.segment(first, count);
    for (int j = 0; j < slot_force.size(); ++j)
      if (slot_force[j] != 0.0) part.noalias() += slot_force[j] * C.col(j).segment(first, count);
  };
  const Eigen::Index half = delta.size() / 2;
  pair_->run([&] { rows(0, half); }, [&] { rows(half, delta.size() - half); });
  return delta;
}

void DynamicTissue::record_newton(const fem::SolveSummary& s, int step_iterations) {
  timings_.newton_iterations += s.iterations;
  timings_.max_step_newton_iterations = std::max(timings_.max_step_newton_iterations, step_iterations);
  if (s.residual == s.residual) timings_.worst_newton_residual = std::max(timings_.worst_newton_residual, s.residual);
}

fem::SolveSummary DynamicTissue::predict() {
  pipeline::Stopwatch clock;
  if (body_->is_linear()) {
    fem::SolveSummary s = euler_->predict(zero_prescribed_, Eigen::VectorXd());
    timings_.predict_s += clock.seconds();
    return s;
  }
  zero_extend(carried_slot_force_, 3 * cache_->size());
  fem::SolveSummary s = euler_->predict(zero_prescribed_, slot_force_to_full(carried_slot_force_));
  step_newton_iterations_ = s.iterations;
  record_newton(s, step_newton_iterations_);
  // The rows see the motion without the carried force (linearised with the cached factor):
  // their total multipliers then replace it.
  if (s.ok()) euler_->correct(-slot_force_response(carried_slot_force_));
  step_slot_force_ = Eigen::VectorXd::Zero(3 * cache_->size());
  round_slot_force_ = carried_slot_force_;  // round 0 is linearised about the carried force
  round_residual_.resize(0);
  round_omega_ = 1.0;
  round_equilibrium_.resize(0);
  timings_.predict_s += clock.seconds();
  return s;
}

Eigen::MatrixXd DynamicTissue::compliance(const std::vector<TissueTerm>& terms, int rows) {
  pipeline::Stopwatch clock;
  timings_.response_columns += cache_->ensure(term_nodes(terms));
  timings_.response_s += clock.seconds();
  clock.reset();
  Eigen::MatrixXd W = cache_->compliance(terms, rows);
  timings_.compliance_s += clock.seconds();
  return W;
}

std::unique_ptr<contact::ComplianceColumns> DynamicTissue::compliance_columns(const std::vector<TissueTerm>& terms,
                                                                              int rows) {
  if (!one_term_per_row(terms, rows)) return nullptr;
  pipeline::Stopwatch clock;
  timings_.response_columns += cache_->ensure(term_nodes(terms));
  timings_.response_s += clock.seconds();
  return cache_->compliance_columns(terms, timings_.compliance_s);
}

void DynamicTissue::correct(const std::vector<TissueTerm>& terms, const Eigen::VectorXd& lambda) {
  if (terms.empty()) return;
  pipeline::Stopwatch clock;
  const Eigen::VectorXd f = cache_->slot_forces(terms, lambda);
  euler_->correct(slot_force_response(f));
  if (!body_->is_linear()) {
    zero_extend(step_slot_force_, f.size());  // the cache may have grown since predict()
    step_slot_force_ += f;
  }
  timings_.correct_s += clock.seconds();
}

void DynamicTissue::equilibrate_with_step_forces() {
  last_equilibrium_ = euler_->equilibrate(slot_force_to_full(step_slot_force_));
  step_newton_iterations_ += last_equilibrium_.iterations;
  record_newton(last_equilibrium_, step_newton_iterations_);
  PROSTASIM_CHECK(last_equilibrium_.ok(), pipeline::InternalError,
                  fmt::format("t = {} s: {} tissue equilibrium with the constraint forces failed ({}): {}",
                              euler_->time_s() + euler_->time_step_s(), name(),
                              to_string(last_equilibrium_.status), last_equilibrium_.message));
}

bool DynamicTissue::begin_constraint_round(const ConstraintRoundOptions& rounds) {
  if (body_->is_linear()) return false;
  pipeline::Stopwatch clock;
  // The round just solved is one evaluation of the fixed-point map G: the forces its state was
  // linearised about (round_slot_force_) -> its Gauss-Seidel forces (step_slot_force_).
  const Eigen::Index n = std::max(step_slot_force_.size(), round_slot_force_.size());
  zero_extend(step_slot_force_, n);
  zero_extend(round_slot_force_, n);
  Eigen::VectorXd residual = step_slot_force_ - round_slot_force_;
  if (rounds.acceleration == RoundAcceleration::aitken && round_residual_.size() > 0) {
    zero_extend(round_residual_, n);
    const Eigen::VectorXd change = residual - round_residual_;
    const double denominator = change.squaredNorm();
    if (denominator > 0.0)
      round_omega_ = std::clamp(-round_omega_ * round_residual_.dot(change) / denominator, rounds.omega_min,
                                rounds.omega_max);
  }
  // omega = 1 (no acceleration, or the first further round): exactly the Gauss-Seidel forces.
  if (round_omega_ != 1.0) step_slot_force_ = round_slot_force_ + round_omega_ * residual;
  round_residual_ = std::move(residual);
  equilibrate_with_step_forces();
  round_equilibrium_ = euler_->displacement();
  // As in predict(): the rows see the equilibrium without this step's forces (linearised with
  // the cached factor), so their multipliers are the step's total forces, >= 0 as before.
  euler_->correct(-slot_force_response(step_slot_force_));
  round_slot_force_ = step_slot_force_;
  step_slot_force_ = Eigen::VectorXd::Zero(3 * cache_->size());
  ++timings_.extra_constraint_rounds;
  timings_.predict_s += clock.seconds();
  return true;
}

double DynamicTissue::constraint_round_change_mm() const {
  if (body_->is_linear()) return 0.0;
  Eigen::VectorXd change = step_slot_force_;
  zero_extend(change, round_slot_force_.size());
  Eigen::VectorXd previous = round_slot_force_;
  zero_extend(previous, change.size());
  change -= previous;
  const Eigen::Index n = change.size();
  const Eigen::VectorXd moved = cache_->gathered().topLeftCorner(n, n) * change;
  double worst = 0.0;
  for (Eigen::Index i = 0; i < n / 3; ++i) worst = std::max(worst, moved.segment<3>(3 * i).norm());
  return worst;
}

void DynamicTissue::commit() {
  pipeline::Stopwatch clock;
  if (!body_->is_linear()) {
    equilibrate_with_step_forces();
    carried_slot_force_ = step_slot_force_;
    round_equilibrium_.resize(0);
  }
  euler_->commit();
  committed_ = euler_->displacement();
  timings_.predict_s += clock.seconds();
}

}  // namespace prostasim::scenario
