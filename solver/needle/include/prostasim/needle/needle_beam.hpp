#pragma once
// The needle: serially linked corotational Timoshenko beams (6 DOFs per node: ux uy uz rx ry rz),
// clamped at its base in the insertion device, which translates it along the guide axis and
// rotates it about that axis. Node 0 is the base, the last node the tip.
//
// The interface the needle-tissue coupling needs is here: the free motion of the needle without
// constraints (one linearised solve from the current state), the compliance A^-1 H^T for any
// constraint rows H (base clamped), and the update with the corrected increment.
// Units: mm, mN, kPa (= mN/mm^2), rad.
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/Sparse>

#include "prostasim/needle/beam_corotational.hpp"

namespace prostasim::needle {

// Material and geometry of a solid needle (defaults: the study's 1 mm Nitinol wire, 45 deg bevel).
struct NeedleParameters {
  double diameter_mm = 1.0;
  double young_modulus_kpa = 7.5e7;  // Nitinol, 75 GPa
  double poisson_ratio = 0.33;
  double length_mm = 60.0;           // base (clamp) to tip
  double element_length_mm = 2.0;    // target; the needle is cut into round(length/this) equal beams
  double bevel_angle_deg = 45.0;     // tip geometry, recorded; the mechanics of the bevel is the
                                     // path curvature of needle_path.hpp, not this angle
};

// Throws InputError naming the field when a parameter is out of range.
void validate_needle_parameters(const NeedleParameters& parameters);

// round(length / element_length), at least 1.
int needle_element_count(const NeedleParameters& parameters);

// Nodes of a straight needle from base_mm along guide_axis.
std::vector<Eigen::Vector3d> straight_needle_nodes(const NeedleParameters& parameters,
                                                   const Eigen::Vector3d& base_mm,
                                                   const Eigen::Vector3d& guide_axis);

// Where the insertion device holds the base: advanced along the guide axis, twisted about it.
struct NeedleBasePose {
  double advance_mm = 0.0;
  double twist_rad = 0.0;
};

// One translational constraint row: direction . (displacement of node).
struct NeedleNodeDirection {
  int node = 0;
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();
};

struct NeedleSolveSettings {
  int max_iterations = 50;          // Newton iterations per load step
  int load_steps = 1;               // load and base motion applied in equal increments
  double relative_tolerance = 1e-10;  // |residual| <= tol * (|f_ext| + |f_internal|)
  double absolute_tolerance_mn = 0.0;  // on top of a roundoff floor ~10 eps (EA/l) extent
};

struct NeedleSolveSummary {
  bool converged = false;
  std::string message;
  int iterations = 0;
  double residual_norm_mn = 0.0;
  double time_s = 0.0;
};

class NeedleBeam {
 public:
  static constexpr int kDofsPerNode = 6;

  // reference_nodes_mm: the stress-free centre line, base first; its length must equal
  // parameters.length_mm (1e-6 relative). The guide axis is the direction of the first element.
  // bevel_side: the side the bevel faces at twist 0 (made orthogonal to the guide axis).
  NeedleBeam(const NeedleParameters& parameters, std::vector<Eigen::Vector3d> reference_nodes_mm,
             const Eigen::Vector3d& bevel_side);

  int node_count() const { return static_cast<int>(reference_.size()); }
  int element_count() const { return static_cast<int>(elements_.size()); }
  int dof_count() const { return kDofsPerNode * node_count(); }
  const NeedleParameters& parameters() const { return parameters_; }
  const BeamSection& section() const { return section_; }
  const CorotationalBeam& element(int e) const { return elements_[e]; }

  const Eigen::Vector3d& reference_position(int node) const { return reference_[node]; }
  const Eigen::Vector3d& position(int node) const { return positions_[node]; }
  const Eigen::Matrix3d& rotation(int node) const { return rotations_[node]; }
  const std::vector<Eigen::Vector3d>& positions() const { return positions_; }
  Eigen::Vector3d tip_position() const { return positions_.back(); }
  // Arc length of a node from the base along the reference centre line.
  double arc_length_mm(int node) const { return arc_lengths_[node]; }
  // The current tip cross-section frame; columns: needle axis, bevel side, their cross product.
  Eigen::Matrix3d tip_frame() const;
  const Eigen::Vector3d& guide_axis() const { return guide_axis_; }

  const NeedleBasePose& base_pose() const { return base_pose_; }
  // Where the next free_motion / solve_static moves the base to.
  void set_base_target(const NeedleBasePose& target);
  const NeedleBasePose& base_target() const { return base_target_; }

  Eigen::VectorXd internal_force() const;     // 6N
  double strain_energy() const;
  Eigen::SparseMatrix<double> tangent_stiffness() const;  // 6N x 6N, all DOFs

  // The force noise that roundoff in the positions (eps |x|) causes through the axial stiffness
  // EA/l: the smallest residual any iteration can reach, in mN.
  double force_roundoff_floor_mn() const;

  // f_external - f_internal, zero on the clamped base DOFs.
  Eigen::VectorXd residual_force(const Eigen::VectorXd& external_load) const;

  // One linearised solve from the current state without constraints: the increment that moves
  // the base to its target and balances external_load (6N nodal forces and moments, global).
  Eigen::VectorXd free_motion(const Eigen::VectorXd& external_load) const;

  // A^-1 rhs with the base clamped (rhs: 6N; base entries ignored, result zero there).
  Eigen::VectorXd solve_clamped(const Eigen::VectorXd& rhs) const;

  // A^-1 H^T (6N x m) for constraint rows H (m x 6N) with the base clamped; A is the current
  // tangent stiffness. H A^-1 H^T is the needle's share of the constraint operator W.
  Eigen::MatrixXd compliance(const Eigen::SparseMatrix<double>& constraint_rows) const;

  // H (m x 6N) for translational rows at nodes.
  Eigen::SparseMatrix<double> constraint_rows(const std::vector<NeedleNodeDirection>& rows) const;

  // Adds translations and applies spins (R <- exp(dw^) R); the base lands exactly on its target.
  void apply_increment(const Eigen::VectorXd& increment);

  // Newton iterations to static equilibrium under external_load with the base at its target.
  NeedleSolveSummary solve_static(const Eigen::VectorXd& external_load,
                                  const NeedleSolveSettings& settings = {});

 private:
  struct Factorization;
  BeamNodePair element_nodes(int e) const;
  const Factorization& factorization() const;
  Eigen::VectorXd base_increment() const;

  NeedleParameters parameters_;
  BeamSection section_;
  std::vector<Eigen::Vector3d> reference_;
  std::vector<double> arc_lengths_;
  std::vector<CorotationalBeam> elements_;
  Eigen::Vector3d guide_axis_;
  std::vector<Eigen::Vector3d> positions_;
  std::vector<Eigen::Matrix3d> rotations_;
  NeedleBasePose base_pose_;
  NeedleBasePose base_target_;
  // Why shared: a copy of the needle in the same state may reuse the factor; any state change
  // drops it.
  mutable std::shared_ptr<const Factorization> factorization_;
};

}  // namespace prostasim::needle
