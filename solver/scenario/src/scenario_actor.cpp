#include "prostasim/scenario/scenario_actor.hpp"

#include <cmath>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::scenario {

int ConstraintAssembly::add_row(contact::ConstraintKind kind, double free_value_mm, double warm_start_lambda,
                                int normal_row, double friction_coefficient) {
  PROSTASIM_CHECK(std::isfinite(free_value_mm), pipeline::InternalError, "constraint row with a non-finite value");
  const int row = problem_.add_row(kind, free_value_mm, normal_row, friction_coefficient);
  warm_start_.conservativeResize(row + 1);
  warm_start_[row] = warm_start_lambda;
  return row;
}

void ConstraintAssembly::set_tissue_term(int row, const std::vector<int>& nodes,
                                         const std::vector<double>& weights,
                                         const Eigen::Vector3d& direction) {
  PROSTASIM_CHECK(row >= 0 && row < rows(), pipeline::InternalError, "tissue term for a row that does not exist");
  PROSTASIM_CHECK(!nodes.empty() && nodes.size() <= 4 && nodes.size() == weights.size(), pipeline::InternalError,
                  "a tissue term has 1 to 4 nodes with one weight each");
  TissueTerm t;
  t.row = row;
  t.count = static_cast<int>(nodes.size());
  for (int a = 0; a < t.count; ++a) {
    t.nodes[a] = nodes[a];
    t.weights[a] = weights[a];
  }
  t.direction = direction;
  terms_.push_back(t);
}

void ConstraintAssembly::add_actor_block(int first_row, Eigen::MatrixXd block) {
  PROSTASIM_CHECK(block.rows() == block.cols() && first_row >= 0 && first_row + block.rows() <= rows(),
                  pipeline::InternalError, "actor compliance block outside the actor's rows");
  blocks_.emplace_back(first_row, std::move(block));
}

int ConstraintAssembly::add_load(const std::vector<int>& nodes, const std::vector<double>& weights,
                                 const Eigen::Vector3d& direction, double force_mN) {
  PROSTASIM_CHECK(std::isfinite(force_mN) && direction.allFinite(), pipeline::InternalError, "applied load that is not finite");
  PROSTASIM_CHECK(!nodes.empty() && nodes.size() <= 4 && nodes.size() == weights.size(), pipeline::InternalError,
                  "an applied load has 1 to 4 nodes with one weight each");
  TissueTerm t;
  t.row = loads();
  t.count = static_cast<int>(nodes.size());
  for (int a = 0; a < t.count; ++a) {
    t.nodes[a] = nodes[a];
    t.weights[a] = weights[a];
  }
  t.direction = direction;
  load_terms_.push_back(t);
  load_forces_.conservativeResize(t.row + 1);
  load_forces_[t.row] = force_mN;
  return t.row;
}

std::vector<TissueTerm> ConstraintAssembly::load_terms() const {
  std::vector<TissueTerm> terms = load_terms_;
  for (TissueTerm& t : terms) t.row += rows();
  return terms;
}

contact::ConstraintProblem ConstraintAssembly::finish(Eigen::MatrixXd tissue_compliance) const {
  contact::ConstraintProblem p = problem_;
  PROSTASIM_CHECK(tissue_compliance.rows() == rows() && tissue_compliance.cols() == rows(),
                  pipeline::InternalError, "tissue compliance has the wrong size");
  for (const auto& [first, block] : blocks_)
    tissue_compliance.block(first, first, block.rows(), block.cols()) += block;
  p.compliance = std::move(tissue_compliance);
  return p;
}

}  // namespace prostasim::scenario
