#include "insertion_report.hpp"

#include <cmath>
#include <sstream>

#include <Eigen/Dense>
#include <fmt/format.h>

#include "diagnosis_report.hpp"

namespace prostasim::diagnosis {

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
  append_naming_rounds(s, in.result, specs, {false, false});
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
