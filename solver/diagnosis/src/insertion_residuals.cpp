#include "prostasim/diagnosis/insertion_residuals.hpp"

#include <cmath>
#include <sstream>

#include <Eigen/Dense>
#include <fmt/format.h>

#include "prostasim/diagnosis/diagnosis.hpp"

namespace prostasim::diagnosis {

InsertionResidualAnalysis analyse_insertion_residuals(const InsertionMeasurements& measured,
                                                      const InsertionPrediction& predicted,
                                                      const InstrumentNoise& noise, const Eigen::Vector3d& axis_in,
                                                      const Eigen::Vector3d& bevel_in) {
  InsertionResidualAnalysis a;
  a.errors = insertion_errors(measured, predicted, noise);
  a.chi_square = a.errors.chi_square;
  a.degrees_of_freedom = a.errors.observations;
  a.p_value = chi_square_upper_tail(a.chi_square, std::max(1, a.degrees_of_freedom));
  const Eigen::Vector3d axis = axis_in.normalized();
  const Eigen::Vector3d bevel = (bevel_in - bevel_in.dot(axis) * axis).normalized();
  const Eigen::Vector3d third = axis.cross(bevel);
  const std::size_t n = measured.tip.size();
  double along = 0, toward = 0, across = 0, deepest = 0;
  Eigen::MatrixXd basis(static_cast<Eigen::Index>(n), 2);
  Eigen::VectorXd bevel_residual(static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    const TipMeasurement& s = measured.tip[i];
    const Eigen::Vector3d r = s.tip_mm - predicted.tip_at(s.time_s);
    along += std::pow(r.dot(axis), 2);
    toward += std::pow(r.dot(bevel), 2);
    across += std::pow(r.dot(third), 2);
    basis(static_cast<Eigen::Index>(i), 0) = s.depth_mm;
    basis(static_cast<Eigen::Index>(i), 1) = s.depth_mm * s.depth_mm;
    bevel_residual[static_cast<Eigen::Index>(i)] = r.dot(bevel);
    deepest = std::max(deepest, s.depth_mm);
  }
  if (n > 0) {
    a.along_needle_rms_mm = std::sqrt(along / n);
    a.toward_bevel_rms_mm = std::sqrt(toward / n);
    a.transversal_rms_mm = std::sqrt(across / n);
  }
  if (n >= 3) {
    const Eigen::Vector2d c = basis.colPivHouseholderQr().solve(bevel_residual);
    a.bevel_linear_part_mm = c[0] * deepest;
    a.bevel_quadratic_part_mm = c[1] * deepest * deepest;
  }
  double marker_along = 0;
  for (const auto& s : measured.markers.markers)
    marker_along += (s.displacement_mm - predicted.displacement_at(predicted.marker_index(s.marker), s.time_s)).dot(axis);
  if (!measured.markers.markers.empty()) a.marker_along_needle_mean_mm = marker_along / measured.markers.markers.size();

  const double sigma = noise.tip_sigma_mm;
  a.findings.push_back(fmt::format(
      "tip RMSE {:.3f} mm over {} samples (noise alone: {:.3f} mm); peak {:.3f} mm at {:.1f} mm depth; chi-square "
      "{:.1f} on {} observations (p = {:.3g}): {}",
      a.errors.tip_rmse_mm, n, a.errors.tip_noise_rmse_mm, a.errors.tip_peak_mm, a.errors.tip_peak_depth_mm,
      a.chi_square, a.degrees_of_freedom, a.p_value,
      a.p_value < 0.01 ? "more than noise, something is missing" : "at the noise level"));
  a.findings.push_back(fmt::format(
      "direction (measured - simulated, RMS): along the needle {:.3f} mm, toward the bevel side {:.3f} mm, "
      "transversal {:.3f} mm (noise {:.3f} mm each)",
      a.along_needle_rms_mm, a.toward_bevel_rms_mm, a.transversal_rms_mm, sigma));
  const double lin = std::abs(a.bevel_linear_part_mm), quad = std::abs(a.bevel_quadratic_part_mm);
  if (std::max(lin, quad) > 2.0 * sigma)
    a.findings.push_back(fmt::format(
        "growth with depth toward the bevel side: {:.3f} mm linear + {:.3f} mm quadratic at {:.0f} mm: {}",
        a.bevel_linear_part_mm, a.bevel_quadratic_part_mm, deepest,
        quad > lin ? "grows like depth squared (a path-curvature difference)"
                   : "grows linearly (an angle, or a curvature the tissue's yield straightens)"));
  if (measured.has_markers())
    a.findings.push_back(fmt::format("markers during the insertion: RMS error {:.3f} mm per component (noise {:.3f} mm); "
                                     "mean residual along the needle {:+.3f} mm (a drag of the tissue along it "
                                     "shows here)",
                                     a.errors.marker_rms_mm, noise.marker_sigma_mm, a.marker_along_needle_mean_mm));
  if (!measured.force.empty()) {
    double mean = 0.0;
    for (const auto& f : measured.force) mean += f.force_mN - predicted.axial_force_at(f.time_s);
    mean /= static_cast<double>(measured.force.size());
    a.findings.push_back(fmt::format("axial insertion force: RMS error {:.1f} mN (load-cell noise {:.1f} mN), mean "
                                     "{:+.1f} mN (measured - simulated; shaft friction shows here)",
                                     a.errors.force_rms_mN, noise.force_sigma_mN, mean));
  }
  return a;
}

nlohmann::json to_json(const InsertionResidualAnalysis& a) {
  return {{"errors", to_json(a.errors)},
          {"chi_square", a.chi_square},
          {"degrees_of_freedom", a.degrees_of_freedom},
          {"p_value", a.p_value},
          {"along_needle_rms_mm", a.along_needle_rms_mm},
          {"toward_bevel_rms_mm", a.toward_bevel_rms_mm},
          {"transversal_rms_mm", a.transversal_rms_mm},
          {"bevel_linear_part_mm", a.bevel_linear_part_mm},
          {"bevel_quadratic_part_mm", a.bevel_quadratic_part_mm},
          {"marker_along_needle_mean_mm", a.marker_along_needle_mean_mm},
          {"findings", a.findings}};
}

}  // namespace prostasim::diagnosis
