#pragma once
// Constraint responses from a cached factor of the system matrix A (free DOFs):
// a constraint row h (1 x free DOFs) measures one scalar of the displacement, e.g. the normal
// displacement of a point inside a tetrahedron: h = n^T sum_a w_a e_a (barycentric weights w).
// For rows H: the response C = A^-1 H^T (free DOFs x rows, one multi-RHS solve), the compliance
// (Delassus operator) W = H C, and for multipliers lambda the correction du = C lambda.
#include <array>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "prostasim/fem/dof_map.hpp"
#include "prostasim/fem/sparse_cholesky.hpp"

namespace prostasim::contact {

class ConstraintRows {
 public:
  explicit ConstraintRows(const fem::DofMap& dofs) : dofs_(&dofs) {}
  // One row per call: n . (sum_a weights[a] u(node[a])); constrained DOFs drop out (their
  // displacement is known). Returns the row index.
  int add_point(const std::vector<int>& nodes, const std::vector<double>& weights,
                const Eigen::Vector3d& direction);
  int add_dof(int dof, double coefficient = 1.0);
  int rows() const { return static_cast<int>(row_entries_.size()); }
  // Sparse H (rows x free DOFs).
  Eigen::SparseMatrix<double, Eigen::RowMajor, int> matrix() const;

 private:
  const fem::DofMap* dofs_;
  std::vector<std::vector<std::pair<int, double>>> row_entries_;
};

struct ComplianceResult {
  Eigen::MatrixXd response;    // A^-1 H^T
  Eigen::MatrixXd compliance;  // W = H A^-1 H^T (symmetric positive semi-definite)
  fem::SolveSummary summary;
};

ComplianceResult compute_compliance(fem::SparseCholesky& factor,
                                    const Eigen::SparseMatrix<double, Eigen::RowMajor, int>& H);

}  // namespace prostasim::contact
