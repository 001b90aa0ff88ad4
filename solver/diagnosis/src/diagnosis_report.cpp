#include "diagnosis_report.hpp"

#include <cmath>
#include <sstream>

#include <fmt/format.h>

namespace prostasim::diagnosis {
namespace {

// |simulated - measured| per marker at the last measured time of each marker.
std::map<int, double> final_marker_errors(const IndentationMeasurements& measured, const IndentationPrediction& p) {
  std::map<int, std::pair<double, Eigen::Vector3d>> last;
  for (const auto& s : measured.markers)
    if (!last.count(s.marker) || s.time_s >= last[s.marker].first) last[s.marker] = {s.time_s, s.displacement_mm};
  std::map<int, double> errors;
  for (const auto& [id, sample] : last)
    errors[id] = (p.displacement_at(p.marker_index(id), sample.first) - sample.second).norm();
  return errors;
}

}  // namespace

const FitResult* find_fit(const DiagnosisRound& round, const std::string& effect) {
  for (const auto& f : round.fits)
    if (f.effect == effect) return &f;
  return nullptr;
}

std::string format_values(const EffectSpec& spec, const std::vector<double>& v, const std::vector<double>& se) {
  std::string text;
  for (std::size_t i = 0; i < spec.parameters.size() && i < v.size(); ++i)
    text += i < se.size() ? fmt::format("{}{} = {:.4g} +- {:.2g}", text.empty() ? "" : ", ", spec.parameters[i].name,
                                        v[i], se[i])
                          : fmt::format("{}{} = {:.4g} (no standard error: unconverged)", text.empty() ? "" : ", ",
                                        spec.parameters[i].name, v[i]);
  return text;
}

std::string format_fit_values(const std::vector<EffectSpec>& specs, const FitResult& fit) {
  std::string text;
  std::size_t offset = 0;
  for (const std::string& name : fit.effects.empty() ? std::vector<std::string>{fit.effect} : fit.effects) {
    const EffectSpec& spec = find_effect(specs, name);
    const auto count = static_cast<std::ptrdiff_t>(spec.parameters.size());
    const auto slice = [&](const std::vector<double>& v) {
      if (v.size() < offset + spec.parameters.size()) return std::vector<double>{};
      return std::vector<double>(v.begin() + static_cast<std::ptrdiff_t>(offset), v.begin() + static_cast<std::ptrdiff_t>(offset) + count);
    };
    const std::string values = format_values(spec, slice(fit.effect_values), slice(fit.standard_errors));
    text += (text.empty() ? "" : "; ") + (fit.effects.size() > 1 ? name + ": " : std::string()) + values;
    offset += spec.parameters.size();
  }
  return text;
}

std::string format_channels(const std::map<std::string, double>& channel_rms) {
  if (channel_rms.size() < 2) return "";
  std::string text;
  for (const auto& [channel, rms] : channel_rms) text += fmt::format("{}{} {:.3f}", text.empty() ? "" : ", ", channel, rms);
  return " (" + text + ")";
}

std::vector<std::pair<std::string, double>> undetectable_candidates(const DiagnosisResult& result) {
  std::vector<std::pair<std::string, double>> out;
  if (result.rounds.empty()) return out;
  // The first round sees every candidate against the plain model.
  for (const auto& s : result.rounds.front().screening)
    if (std::isfinite(s.typical_detection_probability) && s.typical_detection_probability < 0.5)
      out.emplace_back(s.effect, s.typical_detection_probability);
  return out;
}

nlohmann::json diagnosis_report_json(const DiagnosisReportInputs& in) {
  nlohmann::json j;
  j["residual_before"] = to_json(in.before);
  j["residual_after"] = to_json(in.after);
  j["diagnosis"] = to_json(in.result);
  j["added_effects"] = effect_values_to_json(
      [&] {
        EffectValues added;
        for (const auto& name : in.result.added_effects) added[name] = in.result.final_values.at(name);
        return added;
      }(),
      in.experiment.forward->candidates());
  nlohmann::json candidates = nlohmann::json::array();
  for (const auto& s : in.experiment.forward->candidates()) {
    nlohmann::json parameters = nlohmann::json::array();
    for (const auto& p : s.parameters)
      parameters.push_back({{"name", p.name}, {"null", p.null_value}, {"lower", p.lower}, {"upper", p.upper},
                            {"typical", std::isfinite(p.typical) ? nlohmann::json(p.typical) : nlohmann::json()}});
    candidates.push_back({{"effect", s.name}, {"description", s.description}, {"parameters", parameters}});
  }
  j["candidates"] = candidates;
  nlohmann::json undetectable = nlohmann::json::array();
  for (const auto& [name, p] : undetectable_candidates(in.result))
    undetectable.push_back({{"effect", name}, {"detection_probability_at_typical", p}});
  j["not_detectable_at_typical_magnitude"] = undetectable;
  const auto before = final_marker_errors(in.measured, in.predicted_before);
  const auto after = final_marker_errors(in.measured, in.predicted_after);
  nlohmann::json markers = nlohmann::json::array();
  for (const auto& [id, e] : before) {
    double rms_before = 0, rms_after = 0;
    for (const auto& m : in.before.markers)
      if (m.marker == id) rms_before = m.rms_mm;
    for (const auto& m : in.after.markers)
      if (m.marker == id) rms_after = m.rms_mm;
    markers.push_back({{"marker", id},
                       {"final_error_before_mm", e},
                       {"final_error_after_mm", after.at(id)},
                       {"rms_error_before_mm", rms_before},
                       {"rms_error_after_mm", rms_after}});
  }
  j["markers"] = markers;
  const double sigma = in.experiment.noise.marker_sigma_mm;
  j["rmse"] = {{"before_mm", in.before.marker_vector_rmse_mm},
               {"after_mm", in.after.marker_vector_rmse_mm},
               {"noise_rms_mm", std::sqrt(3.0) * sigma},
               {"before_over_noise", in.before.marker_rms_mm / sigma},
               {"after_over_noise", in.after.marker_rms_mm / sigma},
               {"force_before_mN", in.before.force_rms_mN},
               {"force_after_mN", in.after.force_rms_mN},
               {"force_noise_mN", in.experiment.noise.force_sigma_mN}};
  j["corrected_model"] = {{"model", in.files.model.string()}, {"mesh", in.files.mesh.string()},
                          {"notes", in.files.notes}};
  // Series for the figures.
  j["series"] = {{"time_s", in.before.time_s},
                 {"rms_before_mm", in.before.rms_over_time_mm},
                 {"rms_after_mm", in.after.rms_over_time_mm},
                 {"force_time_s", in.before.force_time_s},
                 {"force_residual_before_mN", in.before.force_residual_mN},
                 {"force_residual_after_mN", in.after.force_residual_mN}};
  return j;
}

// The detection limits: how large an effect could be and still not be seen in these data.
void append_detection_limits(std::ostream& s, const DiagnosisResult& result) {
  if (result.detection_limits.empty()) return;
  const auto value = [](double x) { return std::isfinite(x) ? fmt::format("{:.3g}", x) : std::string("-"); };
  s << fmt::format("   The smallest changes these data would show (against the model as given, each alone; seen "
                   "when {} fires; '-': not within the documented range):\n",
                   result.detection_test);
  // One line per parameter: its entries are consecutive (one per power).
  for (const auto& [effect, limits] : result.detection_limits)
    for (std::size_t first = 0; first < limits.size();) {
      std::string text;
      std::size_t k = first;
      for (; k < limits.size() && limits[k].parameter == limits[first].parameter; ++k) {
        const DetectionLimit& d = limits[k];
        text += text.empty() ? "" : "; ";
        text += std::isfinite(d.shift)
                    ? fmt::format("{:.0f} % of the time: {} or {}", 100.0 * d.power, value(d.lower_value),
                                  value(d.upper_value))
                    : fmt::format("{:.0f} % of the time: not alone (no signature at the others' values)",
                                  100.0 * d.power);
      }
      s << fmt::format("     {:<34} {:<28} {}\n", effect, limits[first].parameter, text);
      first = k;
    }
}

void append_naming_rounds(std::ostream& s, const DiagnosisResult& result, const std::vector<EffectSpec>& specs,
                          NamingRoundsStyle style) {
  int round_number = 0;
  for (const auto& round : result.rounds) {
    ++round_number;
    s << fmt::format("   Round {}: residual chi-square {:.1f} on {} dof (p = {:.3g}).\n", round_number, round.chi_square,
                     round.degrees_of_freedom, round.p_value);
    if (style.headers && !round.screening.empty())
      s << "     screening (share of the residual each candidate's sensitivity explains):\n";
    for (const auto& c : round.screening) {
      if (!c.unavailable.empty()) {
        s << fmt::format("       {:<34} unavailable ({})\n", c.effect, c.unavailable);
        continue;
      }
      s << fmt::format("       {:<34} {:6.1f}%  (score {:.1f}, p = {:.2g}){}\n", c.effect, 100.0 * c.explained_fraction,
                       c.score_statistic, c.p_value, c.infeasible.empty() ? "" : "; not fitted: " + c.infeasible);
    }
    if (style.headers && !round.fits.empty()) s << "     fits (held-out prediction error in sigma; AIC):\n";
    for (const auto& f : round.fits)
      s << fmt::format(fmt::runtime(style.headers
                                        ? "       {:<34} {}  held-out {:.3f}{}, AIC {:.1f}, chi-square drop {:.1f}{}\n"
                                        : "       fit {:<30} {}  held-out {:.3f}{}, AIC {:.1f}, chi-square drop {:.1f}{}\n"),
                       f.effect, format_fit_values(specs, f),
                       f.held_out_rms, format_channels(f.held_out_channel_rms), f.aic, f.chi_square_drop,
                       f.rejected.empty() ? "" : "; not added: " + f.rejected);
    s << "     decision: " << round.decision << "\n";
    if (!round.winner.empty()) {
      if (const FitResult* w = find_fit(round, round.winner))
        s << fmt::format("     named: {} with {}\n", round.winner,
                         format_fit_values(specs, *w));
      std::string runners;
      for (const auto& f : round.fits)
        if (f.effect != round.winner) runners += (runners.empty() ? "" : ", ") + f.effect;
      if (style.runners_up && !runners.empty()) s << "     runners-up: " << runners << "\n";
      if (!round.indistinguishable.empty()) {
        std::string names;
        for (const auto& n : round.indistinguishable) names += (names.empty() ? "" : ", ") + n;
        s << "     the data cannot tell these apart from the winner (AIC within 2): " << names << "\n";
      }
    }
    for (const auto& b : round.backward)
      s << fmt::format("     backward step, refitted without {}: {}\n", b.effect, b.decision);
  }
  const auto undetectable = undetectable_candidates(result);
  if (!undetectable.empty()) {
    s << "   Not detectable in these data at their typical magnitude (so never named, even if present):\n";
    for (const auto& [name, p] : undetectable) s << fmt::format("     {:<34} detection probability {:.2f}\n", name, p);
  }
  append_detection_limits(s, result);
}

std::string diagnosis_story(const DiagnosisReportInputs& in) {
  std::ostringstream s;
  const auto& specs = in.experiment.forward->candidates();
  const double sigma = in.experiment.noise.marker_sigma_mm;
  s << "ProstaSim diagnosis\n===================\n\n";
  s << fmt::format("Measured: {} marker samples of {} markers, {} force samples (noise {:.3g} mm per axis, {:.3g} mN).\n\n",
                   in.measured.markers.size(), in.measured.marker_ids().size(), in.measured.force.size(), sigma,
                   in.experiment.noise.force_sigma_mN);
  s << "1. Where the model and the measurement disagree\n";
  for (const auto& line : in.before.findings) s << "   - " << line << "\n";
  s << "\n2. Naming the effect\n";
  append_naming_rounds(s, in.result, specs, {true, true});
  s << "\n3. Conclusion: " << in.result.conclusion << "\n";
  if (in.result.added_effects.empty()) s << "   No effect is added: the model file is written unchanged in content.\n";
  s << "\n4. The corrected model and the gap before and after\n";
  s << "   " << in.files.model.string() << "\n";
  for (const auto& note : in.files.notes) s << "     " << note << "\n";
  s << fmt::format("   marker RMSE (all samples): {:.3f} mm before, {:.3f} mm after; noise RMS {:.3f} mm "
                   "(after / noise = {:.2f})\n",
                   in.before.marker_vector_rmse_mm, in.after.marker_vector_rmse_mm, std::sqrt(3.0) * sigma,
                   in.after.marker_rms_mm / sigma);
  s << fmt::format("   force RMS error: {:.1f} mN before, {:.1f} mN after; noise {:.1f} mN\n", in.before.force_rms_mN,
                   in.after.force_rms_mN, in.experiment.noise.force_sigma_mN);
  s << "   per marker (error at the last sample, mm): marker  before  after\n";
  const auto before = final_marker_errors(in.measured, in.predicted_before);
  const auto after = final_marker_errors(in.measured, in.predicted_after);
  for (const auto& [id, e] : before) s << fmt::format("     {:>6}  {:6.3f}  {:6.3f}\n", id, e, after.at(id));
  s << fmt::format("   after the correction: {}\n", in.after.findings.front());
  return s.str();
}

}  // namespace prostasim::diagnosis
