#include "prostasim/needle/beam_corotational.hpp"

#include <string>

#include "prostasim/needle/beam_rotation.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::needle {
namespace {

// Local DOFs of the 12x12 element that stay deformational once the chord frame absorbs the
// rigid motion: u2 (stretch), rx1 ry1 rz1, rx2 ry2 rz2.
constexpr int kDeformationalDofs[7] = {6, 3, 4, 5, 9, 10, 11};

struct FrameData {
  Eigen::Matrix3d frame;      // R_r = [r1 r2 r3]
  double length;              // current chord length
  Eigen::Vector3d q_local;    // mean triad y axis in the element frame (third component 0)
  Eigen::Vector3d q1_local;   // node 1 triad y axis in the element frame
  Eigen::Vector3d q2_local;
  Eigen::Matrix3d triad1;     // nodal triads R_i R_0
  Eigen::Matrix3d triad2;
};

FrameData element_frame(const BeamNodePair& n, const Eigen::Matrix3d& reference_frame) {
  FrameData d;
  const Eigen::Vector3d chord = n.x2 - n.x1;
  d.length = chord.norm();
  PROSTASIM_CHECK(d.length > 0.0, pipeline::InternalError, "corotational beam: element collapsed to a point");
  const Eigen::Vector3d r1 = chord / d.length;
  d.triad1 = n.r1 * reference_frame;
  d.triad2 = n.r2 * reference_frame;
  const Eigen::Vector3d q1 = d.triad1.col(1);
  const Eigen::Vector3d q2 = d.triad2.col(1);
  const Eigen::Vector3d q = 0.5 * (q1 + q2);
  Eigen::Vector3d r3 = r1.cross(q);
  PROSTASIM_CHECK(r3.norm() > 1e-8, pipeline::InternalError,
                  "corotational beam: nodal triads rotated ~90 degrees away from the chord");
  r3.normalize();
  const Eigen::Vector3d r2 = r3.cross(r1);
  d.frame.col(0) = r1;
  d.frame.col(1) = r2;
  d.frame.col(2) = r3;
  d.q_local = d.frame.transpose() * q;
  d.q1_local = d.frame.transpose() * q1;
  d.q2_local = d.frame.transpose() * q2;
  return d;
}

}  // namespace

CorotationalBeam::CorotationalBeam(const BeamSection& section, const Eigen::Vector3d& reference_x1,
                                   const Eigen::Vector3d& reference_x2,
                                   const Eigen::Vector3d& reference_side)
    : section_(section) {
  reference_length_mm_ = (reference_x2 - reference_x1).norm();
  PROSTASIM_CHECK(reference_length_mm_ > 0.0, pipeline::InputError,
                  "beam element: the two nodes coincide (zero length)");
  reference_frame_ = beam_frame(reference_x2 - reference_x1, reference_side);
  full_local_stiffness_ = timoshenko_local_stiffness(section_, reference_length_mm_);
  for (int a = 0; a < 7; ++a)
    for (int b = 0; b < 7; ++b)
      local_stiffness_(a, b) = full_local_stiffness_(kDeformationalDofs[a], kDeformationalDofs[b]);
}

Eigen::Matrix3d CorotationalBeam::current_frame(const BeamNodePair& nodes) const {
  return element_frame(nodes, reference_frame_).frame;
}

BeamVector7 CorotationalBeam::local_deformation(const BeamNodePair& nodes) const {
  const FrameData d = element_frame(nodes, reference_frame_);
  BeamVector7 p;
  p(0) = d.length - reference_length_mm_;
  p.segment<3>(1) = rotation_log(d.frame.transpose() * d.triad1);
  p.segment<3>(4) = rotation_log(d.frame.transpose() * d.triad2);
  return p;
}

double CorotationalBeam::strain_energy(const BeamNodePair& nodes) const {
  const BeamVector7 p = local_deformation(nodes);
  return 0.5 * p.dot(local_stiffness_ * p);
}

BeamVector12 CorotationalBeam::internal_force(const BeamNodePair& nodes) const {
  const FrameData d = element_frame(nodes, reference_frame_);
  const Eigen::Vector3d theta1 = rotation_log(d.frame.transpose() * d.triad1);
  const Eigen::Vector3d theta2 = rotation_log(d.frame.transpose() * d.triad2);
  BeamVector7 p;
  p << d.length - reference_length_mm_, theta1, theta2;
  const BeamVector7 f_local = local_stiffness_ * p;

  // Spin of the element frame in its own components, dw_r = G^T dp_local, where dp_local holds
  // the local components of [dx1 dw1 dx2 dw2] (Battini & Pacoste 2002).
  const double l = d.length;
  const double q2 = d.q_local(1);
  const double eta = d.q_local(0) / q2;
  Eigen::Matrix<double, 3, 12> gt = Eigen::Matrix<double, 3, 12>::Zero();
  gt(0, 2) = eta / l;
  gt(0, 3) = 0.5 * d.q1_local(1) / q2;
  gt(0, 4) = -0.5 * d.q1_local(0) / q2;
  gt(0, 8) = -eta / l;
  gt(0, 9) = 0.5 * d.q2_local(1) / q2;
  gt(0, 10) = -0.5 * d.q2_local(0) / q2;
  gt(1, 2) = 1.0 / l;
  gt(1, 8) = -1.0 / l;
  gt(2, 1) = -1.0 / l;
  gt(2, 7) = 1.0 / l;

  // d theta_i = T_s^-1(theta_i) (dw_i - dw_r), all in local components.
  Eigen::Matrix<double, 6, 12> p_matrix = Eigen::Matrix<double, 6, 12>::Zero();
  p_matrix.block<3, 3>(0, 3).setIdentity();
  p_matrix.block<3, 3>(3, 9).setIdentity();
  p_matrix.block<3, 12>(0, 0) -= gt;
  p_matrix.block<3, 12>(3, 0) -= gt;
  Eigen::Matrix<double, 6, 1> moments;
  moments.head<3>() = rotation_log_jacobian_inverse(theta1).transpose() * f_local.segment<3>(1);
  moments.tail<3>() = rotation_log_jacobian_inverse(theta2).transpose() * f_local.segment<3>(4);
  const BeamVector12 local_force = p_matrix.transpose() * moments;

  BeamVector12 f;
  for (int b = 0; b < 4; ++b) f.segment<3>(3 * b) = d.frame * local_force.segment<3>(3 * b);
  const Eigen::Vector3d r1 = d.frame.col(0);
  f.segment<3>(0) -= f_local(0) * r1;
  f.segment<3>(6) += f_local(0) * r1;
  return f;
}

BeamMatrix12 CorotationalBeam::tangent_stiffness(const BeamNodePair& nodes) const {
  BeamMatrix12 k;
  const double h_translation = 1e-5 * reference_length_mm_;
  const double h_rotation = 1e-5;
  for (int j = 0; j < 12; ++j) {
    const int node = j / 6;
    const int component = j % 3;
    const bool is_rotation = (j % 6) >= 3;
    const double h = is_rotation ? h_rotation : h_translation;
    BeamNodePair plus = nodes;
    BeamNodePair minus = nodes;
    Eigen::Vector3d& xp = node == 0 ? plus.x1 : plus.x2;
    Eigen::Vector3d& xm = node == 0 ? minus.x1 : minus.x2;
    Eigen::Matrix3d& rp = node == 0 ? plus.r1 : plus.r2;
    Eigen::Matrix3d& rm = node == 0 ? minus.r1 : minus.r2;
    if (is_rotation) {
      const Eigen::Vector3d spin = h * Eigen::Vector3d::Unit(component);
      rp = rotation_exp(spin) * rp;
      rm = rotation_exp(-spin) * rm;
    } else {
      xp(component) += h;
      xm(component) -= h;
    }
    k.col(j) = (internal_force(plus) - internal_force(minus)) / (2.0 * h);
  }
  return k;
}

BeamMatrix12 CorotationalBeam::linear_stiffness_global() const {
  const BeamMatrix12 t = beam_global_from_local(reference_frame_);
  return t.transpose() * full_local_stiffness_ * t;
}

}  // namespace prostasim::needle
