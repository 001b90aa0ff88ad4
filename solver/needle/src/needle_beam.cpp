#include "prostasim/needle/needle_beam.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>

#include "prostasim/needle/beam_chain_solver.hpp"
#include "prostasim/needle/beam_rotation.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::needle {
namespace {

std::string field(const char* name, double value) {
  return std::string("needle parameters: ") + name + " = " + std::to_string(value);
}

bool positive(double v) { return std::isfinite(v) && v > 0.0; }

}  // namespace

void validate_needle_parameters(const NeedleParameters& p) {
  PROSTASIM_CHECK(positive(p.diameter_mm), pipeline::InputError,
                  field("diameter_mm", p.diameter_mm) + " must be positive");
  PROSTASIM_CHECK(positive(p.young_modulus_kpa), pipeline::InputError,
                  field("young_modulus_kpa", p.young_modulus_kpa) + " must be positive");
  PROSTASIM_CHECK(std::isfinite(p.poisson_ratio) && p.poisson_ratio > -1.0 && p.poisson_ratio < 0.5,
                  pipeline::InputError, field("poisson_ratio", p.poisson_ratio) + " must lie in (-1, 0.5)");
  PROSTASIM_CHECK(positive(p.length_mm), pipeline::InputError,
                  field("length_mm", p.length_mm) + " must be positive");
  PROSTASIM_CHECK(positive(p.element_length_mm) && p.element_length_mm <= p.length_mm, pipeline::InputError,
                  field("element_length_mm", p.element_length_mm) +
                      " must be positive and at most length_mm");
  PROSTASIM_CHECK(p.length_mm / p.element_length_mm <= 100000.0, pipeline::InputError,
                  field("element_length_mm", p.element_length_mm) + " gives too many elements");
  PROSTASIM_CHECK(std::isfinite(p.bevel_angle_deg) && p.bevel_angle_deg > 0.0 &&
                      p.bevel_angle_deg <= 90.0,
                  pipeline::InputError, field("bevel_angle_deg", p.bevel_angle_deg) +
                                  " must lie in (0, 90] (90 = symmetric tip)");
}

int needle_element_count(const NeedleParameters& p) {
  return std::max(1, static_cast<int>(std::lround(p.length_mm / p.element_length_mm)));
}

std::vector<Eigen::Vector3d> straight_needle_nodes(const NeedleParameters& p,
                                                   const Eigen::Vector3d& base_mm,
                                                   const Eigen::Vector3d& guide_axis) {
  validate_needle_parameters(p);
  PROSTASIM_CHECK(guide_axis.allFinite() && guide_axis.norm() > 0.0, pipeline::InputError,
                  "needle: the guide axis is zero or not finite");
  const Eigen::Vector3d axis = guide_axis.normalized();
  const int n = needle_element_count(p);
  std::vector<Eigen::Vector3d> nodes(n + 1);
  for (int i = 0; i <= n; ++i) nodes[i] = base_mm + (p.length_mm * i / n) * axis;
  return nodes;
}

struct NeedleBeam::Factorization {
  // Node blocks of the tangent: diagonal[i] = K(i, i), lower[i] = K(i+1, i), upper[i] = K(i, i+1).
  std::vector<BeamChainFactorization::Block> diagonal, lower, upper;
  BeamChainFactorization free_chain;  // nodes 1.. (the base is clamped)
};

NeedleBeam::NeedleBeam(const NeedleParameters& parameters,
                       std::vector<Eigen::Vector3d> reference_nodes_mm,
                       const Eigen::Vector3d& bevel_side)
    : parameters_(parameters), reference_(std::move(reference_nodes_mm)) {
  validate_needle_parameters(parameters_);
  section_ = BeamSection::solid_circle(parameters_.diameter_mm, parameters_.young_modulus_kpa,
                                       parameters_.poisson_ratio);
  PROSTASIM_CHECK(reference_.size() >= 2, pipeline::InputError, "needle: needs at least two nodes");
  arc_lengths_.assign(reference_.size(), 0.0);
  for (std::size_t i = 1; i < reference_.size(); ++i) {
    PROSTASIM_CHECK(reference_[i].allFinite(), pipeline::InputError,
                    "needle: node " + std::to_string(i) + " is not finite");
    const double l = (reference_[i] - reference_[i - 1]).norm();
    PROSTASIM_CHECK(l > 1e-9 * parameters_.length_mm, pipeline::InputError,
                    "needle: nodes " + std::to_string(i - 1) + " and " + std::to_string(i) +
                        " coincide");
    arc_lengths_[i] = arc_lengths_[i - 1] + l;
  }
  PROSTASIM_CHECK(std::abs(arc_lengths_.back() - parameters_.length_mm) <=
                      1e-6 * parameters_.length_mm,
                  pipeline::InputError,
                  "needle: centre line is " + std::to_string(arc_lengths_.back()) +
                      " mm long but length_mm = " + std::to_string(parameters_.length_mm));
  guide_axis_ = (reference_[1] - reference_[0]).normalized();
  PROSTASIM_CHECK(bevel_side.allFinite(), pipeline::InputError, "needle: bevel side is not finite");
  // The bevel side rides along the centre line as each element's local y axis.
  Eigen::Vector3d side = bevel_side;
  for (std::size_t e = 0; e + 1 < reference_.size(); ++e) {
    elements_.emplace_back(section_, reference_[e], reference_[e + 1], side);
    side = elements_.back().reference_frame().col(1);
  }
  positions_ = reference_;
  rotations_.assign(reference_.size(), Eigen::Matrix3d::Identity());
}

Eigen::Matrix3d NeedleBeam::tip_frame() const {
  return rotations_.back() * elements_.back().reference_frame();
}

void NeedleBeam::set_base_target(const NeedleBasePose& target) {
  PROSTASIM_CHECK(std::isfinite(target.advance_mm) && std::isfinite(target.twist_rad), pipeline::InputError,
                  "needle: base target is not finite");
  base_target_ = target;
  // The factor depends on the state only, not on the target: keep it.
}

BeamNodePair NeedleBeam::element_nodes(int e) const {
  return {positions_[e], positions_[e + 1], rotations_[e], rotations_[e + 1]};
}

Eigen::VectorXd NeedleBeam::internal_force() const {
  Eigen::VectorXd f = Eigen::VectorXd::Zero(dof_count());
  for (int e = 0; e < element_count(); ++e)
    f.segment<12>(kDofsPerNode * e) += elements_[e].internal_force(element_nodes(e));
  return f;
}

double NeedleBeam::strain_energy() const {
  double u = 0.0;
  for (int e = 0; e < element_count(); ++e) u += elements_[e].strain_energy(element_nodes(e));
  return u;
}

Eigen::SparseMatrix<double> NeedleBeam::tangent_stiffness() const {
  const Factorization& f = factorization();
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(36 * (3 * node_count() - 2));
  const auto add = [&](int row_node, int col_node, const BeamChainFactorization::Block& b) {
    for (int a = 0; a < 6; ++a)
      for (int c = 0; c < 6; ++c)
        triplets.emplace_back(kDofsPerNode * row_node + a, kDofsPerNode * col_node + c, b(a, c));
  };
  for (int i = 0; i < node_count(); ++i) add(i, i, f.diagonal[i]);
  for (int i = 0; i + 1 < node_count(); ++i) {
    add(i + 1, i, f.lower[i]);
    add(i, i + 1, f.upper[i]);
  }
  Eigen::SparseMatrix<double> k(dof_count(), dof_count());
  k.setFromTriplets(triplets.begin(), triplets.end());
  return k;
}

const NeedleBeam::Factorization& NeedleBeam::factorization() const {
  if (!factorization_) {
    auto f = std::make_shared<Factorization>();
    using Block = BeamChainFactorization::Block;
    f->diagonal.assign(node_count(), Block::Zero());
    f->lower.assign(element_count(), Block::Zero());
    f->upper.assign(element_count(), Block::Zero());
    for (int e = 0; e < element_count(); ++e) {
      const BeamMatrix12 k = elements_[e].tangent_stiffness(element_nodes(e));
      f->diagonal[e] += k.topLeftCorner<6, 6>();
      f->diagonal[e + 1] += k.bottomRightCorner<6, 6>();
      f->lower[e] = k.bottomLeftCorner<6, 6>();
      f->upper[e] = k.topRightCorner<6, 6>();
    }
    f->free_chain.compute(
        std::vector<Block>(f->diagonal.begin() + 1, f->diagonal.end()),
        std::vector<Block>(f->lower.begin() + 1, f->lower.end()),
        std::vector<Block>(f->upper.begin() + 1, f->upper.end()));
    factorization_ = f;
  }
  return *factorization_;
}

double NeedleBeam::force_roundoff_floor_mn() const {
  double extent = 0.0;
  for (const auto& x : positions_) extent = std::max(extent, x.cwiseAbs().maxCoeff());
  extent += parameters_.length_mm + std::abs(base_target_.advance_mm);
  double axial_stiffness = 0.0;
  for (const auto& e : elements_)
    axial_stiffness = std::max(axial_stiffness, section_.young_modulus_kpa * section_.area_mm2 /
                                                    e.reference_length_mm());
  return 10.0 * std::numeric_limits<double>::epsilon() * axial_stiffness * extent *
         std::sqrt(static_cast<double>(node_count()));
}

Eigen::VectorXd NeedleBeam::residual_force(const Eigen::VectorXd& external_load) const {
  PROSTASIM_CHECK(external_load.size() == dof_count(), pipeline::InternalError,
                  "needle: external load has the wrong size");
  Eigen::VectorXd r = external_load - internal_force();
  r.head<kDofsPerNode>().setZero();
  return r;
}

Eigen::VectorXd NeedleBeam::base_increment() const {
  Eigen::VectorXd db(kDofsPerNode);
  db.head<3>() = (base_target_.advance_mm - base_pose_.advance_mm) * guide_axis_;
  // A spin about the guide axis commutes with the base rotation about it: exact for any angle.
  db.tail<3>() = (base_target_.twist_rad - base_pose_.twist_rad) * guide_axis_;
  return db;
}

Eigen::VectorXd NeedleBeam::free_motion(const Eigen::VectorXd& external_load) const {
  const Factorization& f = factorization();
  const int n_free = dof_count() - kDofsPerNode;
  const Eigen::VectorXd db = base_increment();
  Eigen::VectorXd rhs = residual_force(external_load).tail(n_free);
  // Only node 1 couples to the prescribed base motion.
  rhs.head<kDofsPerNode>() -= f.lower[0] * db;
  Eigen::VectorXd dq(dof_count());
  dq.head<kDofsPerNode>() = db;
  dq.tail(n_free) = rhs;
  f.free_chain.solve_in_place(dq.tail(n_free));
  return dq;
}

Eigen::VectorXd NeedleBeam::solve_clamped(const Eigen::VectorXd& rhs) const {
  const int n_free = dof_count() - kDofsPerNode;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(dof_count());
  x.tail(n_free) = rhs.tail(n_free);
  factorization().free_chain.solve_in_place(x.tail(n_free));
  return x;
}

Eigen::MatrixXd NeedleBeam::compliance(const Eigen::SparseMatrix<double>& h) const {
  PROSTASIM_CHECK(h.cols() == dof_count(), pipeline::InternalError,
                  "needle: constraint rows have the wrong number of columns");
  const int n_free = dof_count() - kDofsPerNode;
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(dof_count(), h.rows());
  for (int col = 0; col < h.outerSize(); ++col)
    for (Eigen::SparseMatrix<double>::InnerIterator it(h, col); it; ++it)
      if (it.col() >= kDofsPerNode) c(it.col(), it.row()) = it.value();
  if (h.rows() > 0) factorization().free_chain.solve_in_place(c.bottomRows(n_free));
  return c;
}

Eigen::SparseMatrix<double> NeedleBeam::constraint_rows(
    const std::vector<NeedleNodeDirection>& rows) const {
  std::vector<Eigen::Triplet<double>> triplets;
  for (std::size_t r = 0; r < rows.size(); ++r) {
    PROSTASIM_CHECK(rows[r].node >= 0 && rows[r].node < node_count(), pipeline::InternalError,
                    "needle: constraint on node " + std::to_string(rows[r].node) +
                        " which does not exist");
    for (int c = 0; c < 3; ++c)
      if (rows[r].direction(c) != 0.0)
        triplets.emplace_back(static_cast<int>(r), kDofsPerNode * rows[r].node + c,
                              rows[r].direction(c));
  }
  Eigen::SparseMatrix<double> h(static_cast<int>(rows.size()), dof_count());
  h.setFromTriplets(triplets.begin(), triplets.end());
  return h;
}

void NeedleBeam::apply_increment(const Eigen::VectorXd& dq) {
  PROSTASIM_CHECK(dq.size() == dof_count() && dq.allFinite(), pipeline::InternalError,
                  "needle: increment has the wrong size or is not finite");
  for (int i = 1; i < node_count(); ++i) {
    positions_[i] += dq.segment<3>(kDofsPerNode * i);
    rotations_[i] = rotation_exp(dq.segment<3>(kDofsPerNode * i + 3)) * rotations_[i];
  }
  base_pose_ = base_target_;
  positions_[0] = reference_[0] + base_pose_.advance_mm * guide_axis_;
  rotations_[0] = rotation_about(guide_axis_, base_pose_.twist_rad);
  factorization_.reset();
}

NeedleSolveSummary NeedleBeam::solve_static(const Eigen::VectorXd& external_load,
                                            const NeedleSolveSettings& settings) {
  const auto start = std::chrono::steady_clock::now();
  PROSTASIM_CHECK(settings.load_steps >= 1 && settings.max_iterations >= 1, pipeline::InternalError,
                  "needle: solve settings need at least one load step and one iteration");
  NeedleSolveSummary summary;
  const double roundoff_floor = force_roundoff_floor_mn();
  const NeedleBasePose from = base_pose_;
  const NeedleBasePose to = base_target_;
  for (int step = 1; step <= settings.load_steps; ++step) {
    const double fraction = static_cast<double>(step) / settings.load_steps;
    set_base_target({from.advance_mm + fraction * (to.advance_mm - from.advance_mm),
                     from.twist_rad + fraction * (to.twist_rad - from.twist_rad)});
    const Eigen::VectorXd load = fraction * external_load;
    bool step_converged = false;
    for (int it = 0; it < settings.max_iterations; ++it) {
      apply_increment(free_motion(load));
      ++summary.iterations;
      const Eigen::VectorXd r = residual_force(load);
      summary.residual_norm_mn = r.norm();
      const double scale = load.norm() + internal_force().norm();
      if (summary.residual_norm_mn <= settings.absolute_tolerance_mn +
                                          settings.relative_tolerance * scale + roundoff_floor) {
        step_converged = true;
        break;
      }
    }
    if (!step_converged) {
      summary.message = "Newton did not converge in load step " + std::to_string(step) + " of " +
                        std::to_string(settings.load_steps) + " (residual " +
                        std::to_string(summary.residual_norm_mn) + " mN)";
      summary.time_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      return summary;
    }
  }
  summary.converged = true;
  summary.message = "converged";
  summary.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace prostasim::needle
