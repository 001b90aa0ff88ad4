#pragma once
// W(i, j) = h_i^T G h_j for constraint terms h with a few non-zero entries each, from a dense
// block G of the nodes' responses: the shared kernel of the tissues' compliance(). Why not
// entry-by-entry: with hundreds of contact rows a step the per-entry gathers took most of the
// step; here both products are contiguous axpys (over a tiled transpose), every W(i, j) with
// i <= j sums the same products in the same order as the entry-by-entry loops did, and the lower
// triangle mirrors the upper one.
#include <algorithm>
#include <vector>

#include <Eigen/Core>

#include "prostasim/contact/gauss_seidel.hpp"
#include "prostasim/pipeline/timing.hpp"
#include "prostasim/scenario/scenario_tissue.hpp"

namespace prostasim::scenario::detail {

struct BlockEntry {
  Eigen::Index index;  // row and column of G
  double value;        // weight * direction component
};

// t = a^T in tiles that stay in cache (a plain transposed copy of a few-megabyte matrix reads
// with a stride of a whole column and took a third of the time).
inline void transpose_into(const Eigen::MatrixXd& a, Eigen::MatrixXd& t) {
  t.resize(a.cols(), a.rows());
  constexpr Eigen::Index tile = 16;
  for (Eigen::Index j0 = 0; j0 < a.cols(); j0 += tile)
    for (Eigen::Index i0 = 0; i0 < a.rows(); i0 += tile) {
      const Eigen::Index nj = std::min(tile, a.cols() - j0), ni = std::min(tile, a.rows() - i0);
      t.block(j0, i0, nj, ni) = a.block(i0, j0, ni, nj).transpose();
    }
}

// Work space a caller may keep between steps (hundreds of rows: megabytes a step).
struct TermComplianceWork {
  Eigen::MatrixXd& responses;          // G h_j at the rows read, one column per term
  Eigen::MatrixXd& responses_by_term;  // its transpose
  Eigen::MatrixXd& transposed;         // h_i^T G h_j at (j, i)
};

// entries[t]: term t's entries in G (symmetric; rows and columns indexed alike).
inline Eigen::MatrixXd term_compliance(const Eigen::MatrixXd& G, const std::vector<std::vector<BlockEntry>>& entries,
                                       const std::vector<TissueTerm>& terms, int rows, TermComplianceWork work) {
  const Eigen::Index term_count = static_cast<Eigen::Index>(terms.size());
  Eigen::Index used = 0;
  for (const auto& e : entries)
    for (const BlockEntry& q : e) used = std::max(used, q.index + 1);
  // Column j: G h_j (0 + x is x: the first entry assigns).
  work.responses.resize(used, term_count);
  for (Eigen::Index j = 0; j < term_count; ++j) {
    auto column = work.responses.col(j);
    if (entries[j].empty()) column.setZero();
    for (std::size_t q = 0; q < entries[j].size(); ++q) {
      const BlockEntry& e = entries[j][q];
      if (q == 0)
        column.noalias() = e.value * G.col(e.index).head(used);
      else
        column.noalias() += e.value * G.col(e.index).head(used);
    }
  }
  transpose_into(work.responses, work.responses_by_term);
  // Column i: h_i^T G h_j for j >= i (W is symmetric: the other half is mirrored, which halves
  // this product; the mirrored entries differ from computing them only by rounding).
  work.transposed.resize(term_count, term_count);
  for (Eigen::Index i = 0; i < term_count; ++i) {
    const Eigen::Index below = term_count - i;
    auto column = work.transposed.col(i).tail(below);
    if (entries[i].empty()) column.setZero();
    for (std::size_t q = 0; q < entries[i].size(); ++q) {
      const BlockEntry& p = entries[i][q];
      if (q == 0)
        column.noalias() = p.value * work.responses_by_term.col(p.index).tail(below);
      else
        column.noalias() += p.value * work.responses_by_term.col(p.index).tail(below);
    }
  }
  // Per term pair: W(i, j) = transposed(j, i) for j >= i, and its mirror.
  Eigen::MatrixXd pairs;
  transpose_into(work.transposed, pairs);  // upper triangle valid
  pairs.triangularView<Eigen::StrictlyLower>() = work.transposed.triangularView<Eigen::StrictlyLower>();
  if (one_term_per_row(terms, rows)) return pairs;
  Eigen::MatrixXd W = Eigen::MatrixXd::Zero(rows, rows);
  for (Eigen::Index j = 0; j < term_count; ++j)
    for (Eigen::Index i = 0; i < term_count; ++i) W(terms[i].row, terms[j].row) += pairs(i, j);
  return W;
}

// The same W by columns, for the Gauss-Seidel that reads only the columns of rows that push: the
// guide's hundreds of rows a step are mostly open (32 of 474 push at the end of the indentation),
// and forming all of W was most of the step. Column j: G h_j once (the products and order of
// term_compliance), then h_i^T (G h_j) for every row i. Entries with i <= j (the diagonal
// included) are bit-identical to term_compliance's; those with i > j are h_i^T G h_j where
// term_compliance mirrors h_j^T G h_i (equal up to rounding: G is only symmetric to rounding).
// Terms must be one per row (term t is row t). G must outlive the object, unchanged.
class TermColumns : public contact::ComplianceColumns {
 public:
  TermColumns(const Eigen::MatrixXd& G, std::vector<std::vector<BlockEntry>> entries, double& seconds)
      : G_(&G), entries_(std::move(entries)), seconds_(&seconds) {
    pipeline::Stopwatch clock;
    for (const auto& e : entries_)
      for (const BlockEntry& q : e) used_ = std::max(used_, q.index + 1);
    diagonal_.resize(static_cast<Eigen::Index>(entries_.size()));
    for (std::size_t i = 0; i < entries_.size(); ++i) {
      double d = 0.0;
      for (const BlockEntry& p : entries_[i]) {
        double response = 0.0;  // (G h_i) at p, summed as term_compliance sums its column
        for (const BlockEntry& q : entries_[i]) response += q.value * G(p.index, q.index);
        d += p.value * response;
      }
      diagonal_[static_cast<Eigen::Index>(i)] = d;
    }
    *seconds_ += clock.seconds();
  }
  int rows() const override { return static_cast<int>(entries_.size()); }
  const Eigen::VectorXd& diagonal() const override { return diagonal_; }
  void column(int j, Eigen::Ref<Eigen::VectorXd> out) override {
    pipeline::Stopwatch clock;
    const auto& e = entries_[static_cast<std::size_t>(j)];
    response_.resize(used_);
    response_.setZero();
    for (const BlockEntry& q : e) response_.noalias() += q.value * G_->col(q.index).head(used_);
    for (std::size_t i = 0; i < entries_.size(); ++i) {
      double w = 0.0;
      for (const BlockEntry& p : entries_[i]) w += p.value * response_[p.index];
      out[static_cast<Eigen::Index>(i)] = w;
    }
    *seconds_ += clock.seconds();
  }

 private:
  const Eigen::MatrixXd* G_;
  std::vector<std::vector<BlockEntry>> entries_;
  double* seconds_;  // accumulates the time spent forming W
  Eigen::Index used_ = 0;
  Eigen::VectorXd diagonal_;
  Eigen::VectorXd response_;  // G h_j
};

}  // namespace prostasim::scenario::detail
