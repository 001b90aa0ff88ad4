#include "prostasim/diagnosis/insertion_measurements.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <random>

#include <fmt/format.h>

#include "prostasim/diagnosis/comparison.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::diagnosis {
namespace {

// Time index of a sample on the instruments' common clock (tip and camera at 0.5 s): the
// held-out group, so prefix/rest splits fall between instants.
int time_index(double time_s, double interval_s) { return static_cast<int>(std::llround(time_s / interval_s)); }

}  // namespace

InsertionMeasurements InsertionMeasurements::read(const std::filesystem::path& tip_csv,
                                                  const std::optional<std::filesystem::path>& markers_csv,
                                                  const std::optional<std::filesystem::path>& force_csv) {
  InsertionMeasurements m;
  m.tip_source = tip_csv.string();
  // The one tip-file reader (comparison.hpp): units, increasing time, no retraction.
  for (const TipRow& row : read_tip_rows(tip_csv, true)) m.tip.push_back({*row.time_s, row.depth_mm, row.position_mm});
  if (markers_csv) m.markers = IndentationMeasurements::read(*markers_csv, std::nullopt);
  if (force_csv) {
    const pipeline::CsvTable force = pipeline::CsvTable::read(*force_csv);
    require_unit_columns(force, {"time_s", "axial_force_mN"});
    for (std::size_t r = 0; r < force.row_count(); ++r) {
      ForceMeasurement f{force.number(r, "time_s"), force.number(r, "axial_force_mN")};
      PROSTASIM_CHECK(m.force.empty() || f.time_s > m.force.back().time_s, pipeline::InputError,
                      fmt::format("{}: time_s {} does not increase (row {})", force_csv->string(), f.time_s, r + 1));
      m.force.push_back(f);
    }
    PROSTASIM_CHECK(!m.force.empty(), pipeline::InputError, fmt::format("{}: no force samples", force_csv->string()));
  }
  return m;
}

void InsertionMeasurements::write(const std::filesystem::path& tip_csv,
                                  const std::optional<std::filesystem::path>& markers_csv,
                                  const std::optional<std::filesystem::path>& force_csv) const {
  pipeline::CsvTable table({"time_s", "depth_mm", "x_mm", "y_mm", "z_mm"});
  for (const auto& s : tip)
    table.add_row({pipeline::format_number(s.time_s), fmt::format("{:.4f}", s.depth_mm), fmt::format("{:.5f}", s.tip_mm.x()),
                   fmt::format("{:.5f}", s.tip_mm.y()), fmt::format("{:.5f}", s.tip_mm.z())});
  table.write(tip_csv);
  if (markers_csv) {
    // IndentationMeasurements writes markers.csv and force.csv; the force is empty here, so its
    // header-only file goes to a scratch name and is removed.
    const std::filesystem::path scratch = markers_csv->string() + ".noforce";
    markers.write(*markers_csv, scratch);
    std::filesystem::remove(scratch);
  }
  if (force_csv) {
    pipeline::CsvTable f({"time_s", "axial_force_mN"});
    for (const auto& s : force) f.add_row({pipeline::format_number(s.time_s), fmt::format("{:.3f}", s.force_mN)});
    f.write(*force_csv);
  }
}

double InsertionMeasurements::last_time_s() const {
  double t = tip.empty() ? 0.0 : tip.back().time_s;
  if (!force.empty()) t = std::max(t, force.back().time_s);
  return std::max(t, markers.last_time_s());
}

InsertionMeasurements synthesize_insertion_measurements(const InsertionPrediction& p,
                                                        const std::vector<contact::MarkerDefinition>& markers,
                                                        const InstrumentNoise& noise, unsigned seed, bool add_noise,
                                                        bool with_markers, bool with_force) {
  InsertionMeasurements m;
  m.tip_source = "prostasim-twin";
  std::mt19937 random(seed);
  std::normal_distribution<double> unit(0.0, 1.0);
  const double end = p.end_time_s();
  for (double t : instrument_sample_times(end, noise.tip_interval_s)) {
    TipMeasurement s{t, p.depth_at(t), p.tip_at(t)};
    if (s.depth_mm <= 1e-9) continue;  // still in the guide: the ultrasound does not see it
    if (add_noise)
      for (int a = 0; a < 3; ++a) s.tip_mm[a] += noise.tip_sigma_mm * unit(random);
    m.tip.push_back(s);
  }
  if (with_markers) {
    for (const auto& d : markers) m.markers.reference_position_mm[d.id] = d.position_mm;
    append_marker_samples(m.markers.markers, markers, end, noise, [&](int id, double t) {
      return p.displacement_at(p.marker_index(id), t);
    }, random, unit, add_noise);
  }
  if (with_force) {
    for (double t : instrument_sample_times(end, noise.force_interval_s)) {
      ForceMeasurement f{t, p.axial_force_at(t)};
      if (add_noise) f.force_mN += noise.force_sigma_mN * unit(random);
      m.force.push_back(f);
    }
  }
  return m;
}

void check_insertion_measurements(const InsertionMeasurements& measured, const InsertionPrediction& baseline,
                                  int min_tip_samples) {
  const std::string& file = measured.tip_source;
  PROSTASIM_CHECK(static_cast<int>(measured.tip.size()) >= min_tip_samples, pipeline::InputError,
                  fmt::format("{}: {} tip samples are too few to fit an effect (need at least {})", file,
                              measured.tip.size(), min_tip_samples));
  const double end = baseline.end_time_s();
  // The device's depth is known to better than the ultrasound's 0.1 mm; a mismatch of more
  // than half a millimetre (plus a forward step of interpolation) is another unit, speed or start.
  const double step = baseline.time_s.size() > 1 ? baseline.time_s[1] - baseline.time_s[0] : 1.0;
  const double tolerance_mm = 0.5;
  for (std::size_t i = 0; i < measured.tip.size(); ++i) {
    const TipMeasurement& s = measured.tip[i];
    PROSTASIM_CHECK(s.depth_mm <= baseline.scenario_depth_mm + 1e-6, pipeline::InputError,
                    fmt::format("{}: depth_mm {} (row {}) is beyond the scenario's insertion depth {} mm", file,
                                s.depth_mm, i + 1, baseline.scenario_depth_mm));
    PROSTASIM_CHECK(s.time_s <= end + 1e-6, pipeline::InputError,
                    fmt::format("{}: time_s {} (row {}) is beyond the scenario's end {} s", file, s.time_s, i + 1, end));
    const double expected = baseline.depth_at(s.time_s);
    PROSTASIM_CHECK(std::abs(s.depth_mm - expected) <= tolerance_mm + 1e-9 * step, pipeline::InputError,
                    fmt::format("{}: depth_mm {} at time_s {} (row {}) disagrees with the scenario's insertion "
                                "({:.3f} mm at that time): another unit, speed or start time?",
                                file, s.depth_mm, s.time_s, i + 1, expected));
  }
  if (measured.has_markers()) {
    for (int id : measured.markers.marker_ids()) baseline.marker_index(id);
    PROSTASIM_CHECK(measured.markers.last_time_s() <= end + 1e-6, pipeline::InputError,
                    fmt::format("insertion markers: time_s {} is beyond the scenario's end {} s",
                                measured.markers.last_time_s(), end));
  }
  PROSTASIM_CHECK(measured.force.empty() || measured.force.back().time_s <= end + 1e-6, pipeline::InputError,
                  fmt::format("insertion force: time_s {} is beyond the scenario's end {} s",
                              measured.force.empty() ? 0.0 : measured.force.back().time_s, end));
}

Observations make_insertion_observations(const InsertionMeasurements& measured, const InstrumentNoise& noise) {
  Observations o;
  const std::size_t rows = 3 * (measured.tip.size() + measured.markers.markers.size()) + measured.force.size();
  o.values.resize(static_cast<Eigen::Index>(rows));
  o.sigma.resize(static_cast<Eigen::Index>(rows));
  Eigen::Index r = 0;
  for (const auto& s : measured.tip)
    for (int a = 0; a < 3; ++a, ++r) {
      o.values[r] = s.tip_mm[a];
      o.sigma[r] = noise.tip_sigma_mm;
      o.group.push_back(time_index(s.time_s, noise.tip_interval_s));
      o.labels.push_back(fmt::format("tip {}_mm at {:.1f} mm", "xyz"[a], s.depth_mm));
      o.channel.emplace_back("tip");
    }
  for (const auto& s : measured.markers.markers)
    for (int a = 0; a < 3; ++a, ++r) {
      o.values[r] = s.displacement_mm[a];
      o.sigma[r] = noise.marker_sigma_mm;
      o.group.push_back(time_index(s.time_s, noise.tip_interval_s));
      o.labels.push_back(fmt::format("marker {} d{}_mm at {} s", s.marker, "xyz"[a], s.time_s));
      o.channel.emplace_back("markers");
    }
  for (const auto& f : measured.force) {
    o.values[r] = f.force_mN;
    o.sigma[r] = noise.force_sigma_mN;
    o.group.push_back(time_index(f.time_s, noise.tip_interval_s));
    o.labels.push_back(fmt::format("axial_force_mN at {} s", f.time_s));
    o.channel.emplace_back("force");
    ++r;
  }
  return o;
}

Eigen::VectorXd predicted_insertion_observations(const InsertionPrediction& p, const InsertionMeasurements& measured) {
  Eigen::VectorXd v(
      static_cast<Eigen::Index>(3 * (measured.tip.size() + measured.markers.markers.size()) + measured.force.size()));
  Eigen::Index r = 0;
  for (const auto& s : measured.tip) {
    v.segment<3>(r) = p.tip_at(s.time_s);
    r += 3;
  }
  std::map<int, std::size_t> index;
  for (const auto& s : measured.markers.markers) {
    auto it = index.find(s.marker);
    if (it == index.end()) it = index.emplace(s.marker, p.marker_index(s.marker)).first;
    v.segment<3>(r) = p.displacement_at(it->second, s.time_s);
    r += 3;
  }
  for (const auto& f : measured.force) v[r++] = p.axial_force_at(f.time_s);
  return v;
}

InsertionErrors insertion_errors(const InsertionMeasurements& measured, const InsertionPrediction& p,
                                 const InstrumentNoise& noise) {
  InsertionErrors e;
  TipErrorTally tally;
  for (const auto& s : measured.tip) {
    const Eigen::Vector3d d = p.tip_at(s.time_s) - s.tip_mm;
    tally.add(s.depth_mm, d);
    for (int a = 0; a < 3; ++a) e.lateral_mm.push_back(d[a]);
    e.chi_square += d.squaredNorm() / (noise.tip_sigma_mm * noise.tip_sigma_mm);
  }
  e.tip_rmse_mm = tally.rmse_mm();
  e.tip_peak_mm = tally.peak_error_mm;
  e.tip_peak_depth_mm = tally.peak_error_depth_mm;
  e.depth_mm = std::move(tally.depth_mm);
  e.tip_error_mm = std::move(tally.error_mm);
  e.tip_noise_rmse_mm = std::sqrt(3.0) * noise.tip_sigma_mm;
  double marker_sum = 0.0;
  for (const auto& s : measured.markers.markers) {
    const Eigen::Vector3d d = p.displacement_at(p.marker_index(s.marker), s.time_s) - s.displacement_mm;
    marker_sum += d.squaredNorm();
    e.chi_square += d.squaredNorm() / (noise.marker_sigma_mm * noise.marker_sigma_mm);
  }
  e.marker_rms_mm = measured.markers.markers.empty()
                        ? 0.0
                        : std::sqrt(marker_sum / (3.0 * static_cast<double>(measured.markers.markers.size())));
  double force_sum = 0.0;
  for (const auto& f : measured.force) {
    const double d = p.axial_force_at(f.time_s) - f.force_mN;
    force_sum += d * d;
    e.chi_square += d * d / (noise.force_sigma_mN * noise.force_sigma_mN);
  }
  e.force_rms_mN = measured.force.empty() ? 0.0 : std::sqrt(force_sum / static_cast<double>(measured.force.size()));
  e.observations =
      static_cast<int>(3 * (measured.tip.size() + measured.markers.markers.size()) + measured.force.size());
  return e;
}

nlohmann::json to_json(const InsertionErrors& e) {
  nlohmann::json per = nlohmann::json::array();
  for (std::size_t i = 0; i < e.depth_mm.size(); ++i)
    per.push_back({{"depth_mm", e.depth_mm[i]},
                   {"error_mm", e.tip_error_mm[i]},
                   {"predicted_minus_measured_mm",
                    {e.lateral_mm[3 * i], e.lateral_mm[3 * i + 1], e.lateral_mm[3 * i + 2]}}});
  return {{"tip_rmse_mm", e.tip_rmse_mm},
          {"tip_noise_rmse_mm", e.tip_noise_rmse_mm},
          {"tip_rmse_over_noise", e.tip_noise_rmse_mm > 0 ? e.tip_rmse_mm / e.tip_noise_rmse_mm : 0.0},
          {"tip_peak_error_mm", e.tip_peak_mm},
          {"tip_peak_depth_mm", e.tip_peak_depth_mm},
          {"marker_rms_mm", e.marker_rms_mm},
          {"force_rms_mN", e.force_rms_mN},
          {"chi_square", e.chi_square},
          {"observations", e.observations},
          {"per_depth", per}};
}

InsertionSignal insertion_signal(const InsertionPrediction& with_effect, const InsertionPrediction& without,
                                 const InsertionMeasurements& sampling, const InstrumentNoise& noise) {
  InsertionSignal s;
  const Eigen::VectorXd d =
      predicted_insertion_observations(with_effect, sampling) - predicted_insertion_observations(without, sampling);
  const Eigen::Index tip_rows = static_cast<Eigen::Index>(3 * sampling.tip.size());
  const Eigen::Index force_rows = static_cast<Eigen::Index>(sampling.force.size());
  const Eigen::VectorXd dt = d.head(tip_rows), dm = d.segment(tip_rows, d.size() - tip_rows - force_rows),
                        df = d.tail(force_rows);
  s.tip_rms_mm = tip_rows ? std::sqrt(dt.squaredNorm() / static_cast<double>(tip_rows)) : 0.0;
  for (Eigen::Index r = 0; r + 2 < tip_rows; r += 3) s.tip_max_mm = std::max(s.tip_max_mm, dt.segment<3>(r).norm());
  s.tip_snr = s.tip_rms_mm / noise.tip_sigma_mm;
  s.marker_rms_mm = dm.size() ? std::sqrt(dm.squaredNorm() / static_cast<double>(dm.size())) : 0.0;
  for (Eigen::Index r = 0; r + 2 < dm.size(); r += 3) s.marker_max_mm = std::max(s.marker_max_mm, dm.segment<3>(r).norm());
  s.marker_snr = s.marker_rms_mm / noise.marker_sigma_mm;
  s.force_rms_mN = force_rows ? std::sqrt(df.squaredNorm() / static_cast<double>(force_rows)) : 0.0;
  s.force_snr = s.force_rms_mN / noise.force_sigma_mN;
  s.noncentrality = dt.squaredNorm() / (noise.tip_sigma_mm * noise.tip_sigma_mm) +
                    dm.squaredNorm() / (noise.marker_sigma_mm * noise.marker_sigma_mm) +
                    df.squaredNorm() / (noise.force_sigma_mN * noise.force_sigma_mN);
  return s;
}

nlohmann::json to_json(const InsertionSignal& s) {
  return {{"tip_rms_mm", s.tip_rms_mm},       {"tip_max_mm", s.tip_max_mm},       {"tip_snr", s.tip_snr},
          {"marker_rms_mm", s.marker_rms_mm}, {"marker_max_mm", s.marker_max_mm}, {"marker_snr", s.marker_snr},
          {"force_rms_mN", s.force_rms_mN},   {"force_snr", s.force_snr},         {"noncentrality", s.noncentrality}};
}

std::filesystem::path write_corrected_scenario(const std::filesystem::path& scenario_file, const EffectValues& values,
                                               const std::vector<EffectSpec>& specs,
                                               const std::filesystem::path& out_file) {
  nlohmann::json j = pipeline::read_json_file(scenario_file);
  PROSTASIM_CHECK(j.is_object() && j.contains("needle") && j["needle"].is_object(), pipeline::InputError,
                  fmt::format("{}: no needle section to correct", scenario_file.string()));
  nlohmann::json& n = j["needle"];
  const double kappa = n.value("kappa_bevel_per_mm", 0.0);
  const double delta = effect_parameter(values, specs, effect_names::bevel_curvature, 0);
  const double friction = effect_parameter(values, specs, effect_names::shaft_friction, 0);
  if (delta != 0.0) n["kappa_bevel_per_mm"] = std::max(0.0, kappa + delta);
  if (friction != 0.0) n["shaft_friction_mN_per_mm"] = n.value("shaft_friction_mN_per_mm", 0.0) + friction;
  j["_comment_diagnosis"] = {{"source_scenario", std::filesystem::absolute(scenario_file).string()},
                     {"effects", effect_values_to_json(values, specs)},
                     {"note", "needle effects written in by prostasim-diagnose"}};
  pipeline::write_json_atomic(out_file, j);
  return out_file;
}

}  // namespace prostasim::diagnosis
