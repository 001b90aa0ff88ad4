#pragma once
// A corotational 3-D Timoshenko beam element (after Battini & Pacoste 2002): the element frame
// follows the chord between its nodes and the mean of the nodal triads, so the small-strain
// element of beam_element.hpp stays valid for rotations of many degrees, and a rigid motion of
// any size gives exactly zero internal force.
//
// Global DOFs of one element: [x1 (3), w1 (3), x2 (3), w2 (3)] where w are spatial spins:
// a nodal rotation R is updated as R <- exp(dw^) R. Local deformations (7): the chord stretch
// l - l0 and the rotation vectors of both nodal triads relative to the element frame.
#include <Eigen/Dense>

#include "prostasim/needle/beam_element.hpp"

namespace prostasim::needle {

using BeamVector7 = Eigen::Matrix<double, 7, 1>;
using BeamMatrix7 = Eigen::Matrix<double, 7, 7>;

// Current position and rotation (from the reference configuration) of the two element nodes.
struct BeamNodePair {
  Eigen::Vector3d x1, x2;
  Eigen::Matrix3d r1, r2;
};

class CorotationalBeam {
 public:
  // reference_side: the local y axis in the reference configuration (made orthogonal to the chord).
  CorotationalBeam(const BeamSection& section, const Eigen::Vector3d& reference_x1,
                   const Eigen::Vector3d& reference_x2, const Eigen::Vector3d& reference_side);

  // [l - l0, theta1 (3), theta2 (3)] in the current element frame.
  BeamVector7 local_deformation(const BeamNodePair& nodes) const;

  // The current element frame (columns: chord, local y, local z).
  Eigen::Matrix3d current_frame(const BeamNodePair& nodes) const;

  double strain_energy(const BeamNodePair& nodes) const;

  // Internal nodal forces and moments, global components: the gradient of the strain energy
  // with respect to nodal translations and spins.
  BeamVector12 internal_force(const BeamNodePair& nodes) const;

  // d(internal force)/d(translations, spins) by central differences of internal_force: exact to
  // ~1e-9 relative, consistent with the force by construction, and cheap for 12 DOFs.
  BeamMatrix12 tangent_stiffness(const BeamNodePair& nodes) const;

  // The small-displacement stiffness in global axes, T^T K_local T at the reference frame.
  BeamMatrix12 linear_stiffness_global() const;

  double reference_length_mm() const { return reference_length_mm_; }
  const Eigen::Matrix3d& reference_frame() const { return reference_frame_; }
  const BeamMatrix7& local_stiffness() const { return local_stiffness_; }

 private:
  BeamSection section_;
  double reference_length_mm_;
  Eigen::Matrix3d reference_frame_;
  BeamMatrix7 local_stiffness_;
  BeamMatrix12 full_local_stiffness_;
};

}  // namespace prostasim::needle
