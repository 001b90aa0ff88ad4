#include "prostasim/diagnosis/insertion_report.hpp"

#include <cmath>
#include <sstream>

#include <Eigen/Dense>
#include <fmt/format.h>

#include "prostasim/diagnosis/twin_report.hpp"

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

nlohmann::json insertion_report_json(const InsertionReportInputs& in) {
  nlohmann::json j;
  j["experiment"] = "insertion";
  j["residual_before"] = to_json(in.before);
  j["residual_after"] = to_json(in.after);
  j["diagnosis"] = to_json(in.result);
  EffectValues added;
  for (const auto& name : in.result.added_effects) added[name] = in.result.final_values.at(name);
  j["added_effects"] = effect_values_to_json(added, in.candidates);
  nlohmann::json undetectable = nlohmann::json::array();
  for (const auto& [name, p] : undetectable_candidates(in.result))
    undetectable.push_back({{"effect", name}, {"detection_probability_at_typical", p}});
  j["not_detectable_at_typical_magnitude"] = undetectable;
  j["rmse"] = {{"tip_before_mm", in.before.errors.tip_rmse_mm},
               {"tip_after_mm", in.after.errors.tip_rmse_mm},
               {"tip_noise_rmse_mm", in.before.errors.tip_noise_rmse_mm},
               {"tip_after_over_noise", in.after.errors.tip_rmse_mm / in.before.errors.tip_noise_rmse_mm},
               {"tip_peak_before_mm", in.before.errors.tip_peak_mm},
               {"tip_peak_after_mm", in.after.errors.tip_peak_mm},
               {"marker_before_mm", in.before.errors.marker_rms_mm},
               {"marker_after_mm", in.after.errors.marker_rms_mm},
               {"axial_force_before_mN", in.before.errors.force_rms_mN},
               {"axial_force_after_mN", in.after.errors.force_rms_mN}};
  j["series"] = {{"depth_mm", in.before.errors.depth_mm},
                 {"tip_error_before_mm", in.before.errors.tip_error_mm},
                 {"tip_error_after_mm", in.after.errors.tip_error_mm}};
  j["written"] = in.written;
  return j;
}

std::string insertion_story(const InsertionReportInputs& in) {
  std::ostringstream s;
  const auto& specs = in.candidates;
  s << "ProstaSim diagnosis: needle insertion\n=====================================\n\n";
  s << fmt::format("Measured: {} ultrasound tip samples to {:.1f} mm depth{}.\n\n", in.measured.tip.size(),
                   in.measured.tip.empty() ? 0.0 : in.measured.tip.back().depth_mm,
                   in.measured.has_markers()
                       ? fmt::format(", {} marker samples of {} markers", in.measured.markers.markers.size(),
                                     in.measured.markers.marker_ids().size())
                       : "");
  s << "1. Where the simulated and the measured tip disagree\n";
  for (const auto& line : in.before.findings) s << "   - " << line << "\n";
  s << "\n2. Naming the effect (held-out: fit the first part of the insertion, predict the rest)\n";
  int number = 0;
  for (const auto& round : in.result.rounds) {
    ++number;
    s << fmt::format("   Round {}: residual chi-square {:.1f} on {} dof (p = {:.3g}).\n", number, round.chi_square,
                     round.degrees_of_freedom, round.p_value);
    for (const auto& c : round.screening) {
      if (!c.unavailable.empty()) {
        s << fmt::format("       {:<34} unavailable ({})\n", c.effect, c.unavailable);
        continue;
      }
      s << fmt::format("       {:<34} {:6.1f}%  (score {:.1f}, p = {:.2g})\n", c.effect, 100.0 * c.explained_fraction,
                       c.score_statistic, c.p_value);
    }
    for (const auto& f : round.fits)
      s << fmt::format("       fit {:<30} {}  held-out {:.3f}, AIC {:.1f}, chi-square drop {:.1f}\n", f.effect,
                       format_values(find_effect(specs, f.effect), f.effect_values, f.standard_errors), f.held_out_rms,
                       f.aic, f.chi_square_drop);
    s << "     decision: " << round.decision << "\n";
    if (!round.winner.empty()) {
      if (const FitResult* w = find_fit(round, round.winner))
        s << fmt::format("     named: {} with {}\n", round.winner,
                         format_values(find_effect(specs, round.winner), w->effect_values, w->standard_errors));
      if (!round.indistinguishable.empty()) {
        std::string names;
        for (const auto& n : round.indistinguishable) names += (names.empty() ? "" : ", ") + n;
        s << "     the data cannot tell these apart from the winner (AIC within 2): " << names << "\n";
      }
    }
  }
  const auto undetectable = undetectable_candidates(in.result);
  if (!undetectable.empty()) {
    s << "   Not detectable in these data at their typical magnitude (so never named, even if present):\n";
    for (const auto& [name, p] : undetectable) s << fmt::format("     {:<34} detection probability {:.2f}\n", name, p);
  }
  s << "\n3. Conclusion: " << in.result.conclusion << "\n";
  s << "\n4. The corrected model and the gap before and after\n";
  for (const auto& w : in.written) s << "   " << w << "\n";
  s << fmt::format("   tip RMSE {:.3f} mm before, {:.3f} mm after; noise alone {:.3f} mm (after / noise = {:.2f}); "
                   "peak {:.3f} -> {:.3f} mm\n",
                   in.before.errors.tip_rmse_mm, in.after.errors.tip_rmse_mm, in.before.errors.tip_noise_rmse_mm,
                   in.after.errors.tip_rmse_mm / in.before.errors.tip_noise_rmse_mm, in.before.errors.tip_peak_mm,
                   in.after.errors.tip_peak_mm);
  if (in.measured.has_markers())
    s << fmt::format("   marker RMS error {:.3f} mm before, {:.3f} mm after\n", in.before.errors.marker_rms_mm,
                     in.after.errors.marker_rms_mm);
  if (!in.measured.force.empty())
    s << fmt::format("   axial insertion force RMS error {:.1f} mN before, {:.1f} mN after\n",
                     in.before.errors.force_rms_mN, in.after.errors.force_rms_mN);
  s << "   tip error per depth (mm):  depth  before  after\n";
  const auto& d = in.before.errors.depth_mm;
  const std::size_t every = std::max<std::size_t>(1, d.size() / 12);
  for (std::size_t i = 0; i < d.size(); i += every)
    s << fmt::format("                             {:5.1f}  {:6.3f}  {:6.3f}\n", d[i], in.before.errors.tip_error_mm[i],
                     in.after.errors.tip_error_mm[i]);
  s << "   after the correction: " << in.after.findings.front() << "\n";
  return s.str();
}

}  // namespace prostasim::diagnosis
