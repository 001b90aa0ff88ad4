#pragma once
// Standalone insertion: the needle beam pushed into a rigid ("infinitely stiff") medium
// whose only response is the path the bevel tip cuts. The shaft inside is held exactly on the
// path by bilateral sliding constraints (two normals per node, motion along the path free), the
// tip by the tip constraint (on the extension of the path along the cutting direction), solved
// for Lagrange multipliers with the needle compliance: the tissue-free special case of the
// coupling (W = H_n A_n^-1 H_n^T), so it exercises the same interface the tissue coupling uses.
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "prostasim/needle/needle_beam.hpp"
#include "prostasim/needle/needle_path.hpp"

namespace prostasim::testing {

enum class NeedleConstraintMethod { direct, gauss_seidel };

struct StiffMediumSettings {
  int max_iterations = 30;                 // Newton iterations per (sub-)step
  double constraint_tolerance_mm = 1e-7;   // max |normal offset| of a constrained node
  double force_relative_tolerance = 1e-9;  // |f_ext - f_int + H^T lambda| / |H^T lambda|
  double max_twist_step_deg = 15.0;        // larger base rotations are split into sub-steps
  NeedleConstraintMethod method = NeedleConstraintMethod::direct;
  int gauss_seidel_iterations = 5000;
  double gauss_seidel_tolerance_mm = 1e-10;
};

struct InsertionStepReport {
  double advance_mm = 0.0;     // base travel since the start
  double depth_mm = 0.0;       // length of the cut path
  double time_s = 0.0;
  Eigen::Vector3d tip_mm = Eigen::Vector3d::Zero();
  int iterations = 0;
  int constraint_count = 0;    // rows: 2 per constrained node
  double max_constraint_residual_mm = 0.0;
  double force_residual_mn = 0.0;
  int gauss_seidel_sweeps = 0;  // last solve, when Gauss-Seidel is used
  bool converged = false;
  std::string message;
  std::vector<int> constrained_nodes;
  Eigen::VectorXd multipliers_mn;  // two per constrained node, along its two path normals
};

class NeedleInStiffMedium {
 public:
  // The needle lies straight along guide_axis from its base at guide_point_mm; the medium's
  // surface is crossed at entry_point_mm, which must lie on the needle axis at or beyond the
  // tip (a needle starting inside the medium, or off its entry point, is an InputError).
  NeedleInStiffMedium(const prostasim::needle::NeedleParameters& parameters, const Eigen::Vector3d& guide_point_mm,
                      const Eigen::Vector3d& guide_axis, const Eigen::Vector3d& bevel_side,
                      const Eigen::Vector3d& entry_point_mm, double kappa_bevel_per_mm,
                      prostasim::needle::RotationSchedule schedule = {}, double insertion_speed_mm_per_s = 1.0,
                      StiffMediumSettings settings = {});

  // Advances the base by ds_mm: cuts the path, turns the needle by the schedule, solves.
  InsertionStepReport step(double ds_mm);

  const prostasim::needle::NeedleBeam& needle() const { return needle_; }
  const prostasim::needle::CutPath& path() const { return path_; }
  double advance_mm() const { return advance_mm_; }
  double time_s() const { return advance_mm_ / speed_; }

 private:
  double schedule_key(double advance_mm) const;
  double depth_at(double advance_mm) const;
  void solve_constraints(double advance_mm, InsertionStepReport& report);

  prostasim::needle::NeedleBeam needle_;
  prostasim::needle::CutPath path_;
  prostasim::needle::RotationSchedule schedule_;
  double speed_;
  StiffMediumSettings settings_;
  double gap_mm_;  // distance from the initial tip to the entry point
  double advance_mm_ = 0.0;
};

// Solves W lambda = -delta by projected-free (bilateral) Gauss-Seidel; returns sweeps used.
int needle_gauss_seidel(const Eigen::MatrixXd& w, const Eigen::VectorXd& delta,
                        Eigen::VectorXd& lambda, int max_sweeps, double tolerance);

}  // namespace prostasim::testing
