#include "prostasim/contact/constraint_compliance.hpp"

#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/timing.hpp"

namespace prostasim::contact {

int ConstraintRows::add_point(const std::vector<int>& nodes, const std::vector<double>& weights,
                              const Eigen::Vector3d& direction) {
  PROSTASIM_CHECK(nodes.size() == weights.size(), pipeline::InternalError, "nodes and weights differ in size");
  std::vector<std::pair<int, double>> entries;
  for (std::size_t a = 0; a < nodes.size(); ++a)
    for (int i = 0; i < 3; ++i) {
      const int f = dofs_->free_index(3 * nodes[a] + i);
      const double value = weights[a] * direction[i];
      if (f >= 0 && value != 0.0) entries.emplace_back(f, value);
    }
  row_entries_.push_back(std::move(entries));
  return rows() - 1;
}

int ConstraintRows::add_dof(int dof, double coefficient) {
  std::vector<std::pair<int, double>> entries;
  const int f = dofs_->free_index(dof);
  if (f >= 0) entries.emplace_back(f, coefficient);
  row_entries_.push_back(std::move(entries));
  return rows() - 1;
}

Eigen::SparseMatrix<double, Eigen::RowMajor, int> ConstraintRows::matrix() const {
  std::vector<Eigen::Triplet<double>> triplets;
  for (int r = 0; r < rows(); ++r)
    for (const auto& [col, value] : row_entries_[r]) triplets.emplace_back(r, col, value);
  Eigen::SparseMatrix<double, Eigen::RowMajor, int> H(rows(), dofs_->free_count());
  H.setFromTriplets(triplets.begin(), triplets.end());
  return H;
}

ComplianceResult compute_compliance(fem::SparseCholesky& factor,
                                    const Eigen::SparseMatrix<double, Eigen::RowMajor, int>& H) {
  pipeline::Stopwatch clock;
  ComplianceResult result;
  const Eigen::MatrixXd Ht = Eigen::MatrixXd(H.transpose());
  result.summary = factor.solve(Ht, result.response);
  if (!result.summary.ok()) return result;
  result.compliance = H * result.response;
  // Symmetric in exact arithmetic; remove round-off so Gauss-Seidel sees a symmetric operator.
  result.compliance = 0.5 * (result.compliance + result.compliance.transpose()).eval();
  result.summary.seconds = clock.seconds();
  result.summary.message = "compliance of " + std::to_string(H.rows()) + " constraint rows";
  return result;
}

}  // namespace prostasim::contact
