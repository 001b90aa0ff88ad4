#include "needle_stiff_medium.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "prostasim/needle/beam_element.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::testing {
namespace {
constexpr double kPi = 3.14159265358979323846;
}

int needle_gauss_seidel(const Eigen::MatrixXd& w, const Eigen::VectorXd& delta,
                        Eigen::VectorXd& lambda, int max_sweeps, double tolerance) {
  const Eigen::Index m = w.rows();
  if (lambda.size() != m) lambda = Eigen::VectorXd::Zero(m);
  for (int sweep = 1; sweep <= max_sweeps; ++sweep) {
    double worst = 0.0;
    for (Eigen::Index i = 0; i < m; ++i) {
      const double violation = delta(i) + w.row(i).dot(lambda);
      lambda(i) -= violation / w(i, i);
      worst = std::max(worst, std::abs(violation));
    }
    if (worst <= tolerance) return sweep;
  }
  return max_sweeps;
}

NeedleInStiffMedium::NeedleInStiffMedium(const prostasim::needle::NeedleParameters& parameters,
                                         const Eigen::Vector3d& guide_point_mm,
                                         const Eigen::Vector3d& guide_axis,
                                         const Eigen::Vector3d& bevel_side,
                                         const Eigen::Vector3d& entry_point_mm,
                                         double kappa_bevel_per_mm, prostasim::needle::RotationSchedule schedule,
                                         double insertion_speed_mm_per_s,
                                         StiffMediumSettings settings)
    : needle_(parameters, prostasim::needle::straight_needle_nodes(parameters, guide_point_mm, guide_axis), bevel_side),
      path_(entry_point_mm, guide_axis, prostasim::needle::beam_frame(guide_axis, bevel_side).col(1), kappa_bevel_per_mm),
      schedule_(std::move(schedule)),
      speed_(insertion_speed_mm_per_s),
      settings_(settings) {
  PROSTASIM_CHECK(std::isfinite(speed_) && speed_ > 0.0, pipeline::InputError,
                  "needle insertion: insertion_speed_mm_per_s must be positive");
  const Eigen::Vector3d axis = needle_.guide_axis();
  const Eigen::Vector3d from_tip = entry_point_mm - needle_.tip_position();
  const double along = from_tip.dot(axis);
  const double off_axis = (from_tip - along * axis).norm();
  const double tolerance = 1e-6 * parameters.length_mm;
  PROSTASIM_CHECK(off_axis <= tolerance, pipeline::InputError,
                  "needle insertion: the entry point is " + std::to_string(off_axis) +
                      " mm off the needle axis; the needle must point at it");
  PROSTASIM_CHECK(along >= -tolerance, pipeline::InputError,
                  "needle insertion: the needle tip starts " + std::to_string(-along) +
                      " mm inside the medium; it must start at the surface or in the guide");
  gap_mm_ = std::max(0.0, along);
  needle_.set_base_target({0.0, schedule_.angle_rad_at(schedule_key(0.0))});
  needle_.solve_static(Eigen::VectorXd::Zero(needle_.dof_count()));
  path_.set_needle_angle(schedule_.angle_rad_at(schedule_key(0.0)));
}

double NeedleInStiffMedium::depth_at(double advance_mm) const {
  return std::max(0.0, advance_mm - gap_mm_);
}

double NeedleInStiffMedium::schedule_key(double advance_mm) const {
  return schedule_.key() == prostasim::needle::RotationSchedule::Key::depth_mm ? depth_at(advance_mm)
                                                            : advance_mm / speed_;
}

InsertionStepReport NeedleInStiffMedium::step(double ds_mm) {
  PROSTASIM_CHECK(std::isfinite(ds_mm) && ds_mm >= 0.0, pipeline::InputError,
                  "needle insertion: step must be >= 0 mm");
  PROSTASIM_CHECK(depth_at(advance_mm_ + ds_mm) <= needle_.parameters().length_mm, pipeline::InputError,
                  "needle insertion: depth " + std::to_string(depth_at(advance_mm_ + ds_mm)) +
                      " mm would push the base into the medium (needle length " +
                      std::to_string(needle_.parameters().length_mm) + " mm)");
  const double start = advance_mm_;
  const double end = advance_mm_ + ds_mm;
  // 1. The tip cuts: only the part of the advance beyond the entry point.
  const double cut = depth_at(end) - path_.length_mm();
  if (cut > 0.0)
    path_.advance(cut, schedule_, schedule_key(std::max(start, gap_mm_)), schedule_key(end));
  else
    path_.set_needle_angle(schedule_.angle_rad_at(schedule_key(end)));

  // 2. The device moves the base; a large rotation is applied in sub-steps.
  const double twist_from = needle_.base_pose().twist_rad;
  const double twist_to = schedule_.angle_rad_at(schedule_key(end));
  const int pieces = std::max(
      1, static_cast<int>(std::ceil(std::abs(twist_to - twist_from) /
                                    (settings_.max_twist_step_deg * kPi / 180.0) - 1e-12)));
  InsertionStepReport report;
  for (int p = 1; p <= pieces; ++p) {
    const double f = static_cast<double>(p) / pieces;
    needle_.set_base_target({start + f * ds_mm, twist_from + f * (twist_to - twist_from)});
    solve_constraints(end, report);
    if (!report.converged) break;
  }
  advance_mm_ = end;
  report.advance_mm = end;
  report.depth_mm = path_.length_mm();
  report.time_s = time_s();
  report.tip_mm = needle_.tip_position();
  return report;
}

void NeedleInStiffMedium::solve_constraints(double advance_mm, InsertionStepReport& report) {
  const double length = needle_.parameters().length_mm;
  const double depth = depth_at(advance_mm);
  const Eigen::VectorXd no_load = Eigen::VectorXd::Zero(needle_.dof_count());
  report.converged = false;
  for (int it = 0; it < settings_.max_iterations; ++it) {
    // Constraints from the current state: nodes inside the medium keep to the path normals.
    std::vector<prostasim::needle::NeedleNodeDirection> rows;
    std::vector<int> nodes;
    std::vector<double> gaps;
    for (int i = 1; i < needle_.node_count(); ++i) {
      const double inside = depth - (length - needle_.arc_length_mm(i));
      if (inside <= 1e-9 * length) continue;
      const prostasim::needle::PathPoint on_path = path_.project(needle_.position(i));
      const Eigen::Matrix3d frame = prostasim::needle::beam_frame(on_path.tangent, path_.bevel_side());
      nodes.push_back(i);
      for (int c = 1; c <= 2; ++c) {
        rows.push_back({i, frame.col(c)});
        gaps.push_back(frame.col(c).dot(needle_.position(i) - on_path.position));
      }
    }
    const Eigen::VectorXd dq_free = needle_.free_motion(no_load);
    Eigen::VectorXd dq = dq_free;
    Eigen::VectorXd lambda;
    Eigen::SparseMatrix<double> h;
    if (!rows.empty()) {
      h = needle_.constraint_rows(rows);
      const Eigen::MatrixXd c = needle_.compliance(h);
      const Eigen::MatrixXd w = h * c;
      const Eigen::VectorXd delta_free =
          Eigen::Map<const Eigen::VectorXd>(gaps.data(), static_cast<Eigen::Index>(gaps.size())) +
          h * dq_free;
      if (settings_.method == NeedleConstraintMethod::direct) {
        // Why LU: the spin-based beam tangent is not symmetric away from equilibrium (bent and
        // twisted), so neither is W.
        lambda = w.partialPivLu().solve(-delta_free);
      } else {
        lambda = report.multipliers_mn.size() == static_cast<Eigen::Index>(rows.size())
                     ? report.multipliers_mn
                     : Eigen::VectorXd::Zero(static_cast<Eigen::Index>(rows.size()));
        report.gauss_seidel_sweeps =
            needle_gauss_seidel(w, delta_free, lambda, settings_.gauss_seidel_iterations,
                                settings_.gauss_seidel_tolerance_mm);
      }
      dq += c * lambda;
    }
    needle_.apply_increment(dq);
    ++report.iterations;

    // Residuals after the correction: constraint offsets and force balance with lambda.
    double worst_gap = 0.0;
    for (int i : nodes) {
      const prostasim::needle::PathPoint on_path = path_.project(needle_.position(i));
      const Eigen::Vector3d off = needle_.position(i) - on_path.position;
      worst_gap = std::max(worst_gap, (off - off.dot(on_path.tangent) * on_path.tangent).norm());
    }
    Eigen::VectorXd force = needle_.residual_force(no_load);
    double scale = 0.0;
    if (!rows.empty()) {
      const Eigen::VectorXd reaction = h.transpose() * lambda;
      force += reaction;
      force.head<prostasim::needle::NeedleBeam::kDofsPerNode>().setZero();
      scale = reaction.norm();
    }
    report.max_constraint_residual_mm = worst_gap;
    report.force_residual_mn = force.norm();
    report.constrained_nodes = nodes;
    report.multipliers_mn = lambda;
    report.constraint_count = static_cast<int>(rows.size());
    if (worst_gap <= settings_.constraint_tolerance_mm &&
        report.force_residual_mn <= settings_.force_relative_tolerance * scale +
                                        needle_.force_roundoff_floor_mn()) {
      report.converged = true;
      report.message = "converged";
      return;
    }
  }
  report.message = "constraint iterations did not converge (offset " +
                   std::to_string(report.max_constraint_residual_mm) + " mm, force residual " +
                   std::to_string(report.force_residual_mn) + " mN)";
}

}  // namespace prostasim::testing
