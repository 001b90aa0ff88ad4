#include "prostasim/diagnosis/indentation_measurements.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <set>

#include <fmt/format.h>

#include "prostasim/diagnosis/comparison.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::diagnosis {

IndentationMeasurements IndentationMeasurements::read(const std::filesystem::path& markers_csv,
                                                      const std::optional<std::filesystem::path>& force_csv) {
  IndentationMeasurements m;
  // The one marker-file reader (comparison.hpp): units, increasing time per marker, x - dx fixed.
  for (const MarkerRow& row : read_marker_rows(markers_csv, true)) {
    if (row.position_mm && !m.reference_position_mm.count(row.marker))
      m.reference_position_mm[row.marker] = *row.position_mm - row.displacement_mm;
    m.markers.push_back({row.marker, *row.time_s, row.displacement_mm});
  }
  PROSTASIM_CHECK(!m.markers.empty(), pipeline::InputError, fmt::format("{}: no marker samples", markers_csv.string()));
  if (force_csv) {
    const pipeline::CsvTable force = pipeline::CsvTable::read(*force_csv);
    require_unit_columns(force, {"time_s", "contact_force_mN"});
    for (std::size_t r = 0; r < force.row_count(); ++r) {
      ForceMeasurement f{force.number(r, "time_s"), force.number(r, "contact_force_mN")};
      PROSTASIM_CHECK(m.force.empty() || f.time_s > m.force.back().time_s, pipeline::InputError,
                      fmt::format("{}: time_s {} does not increase (row {})", force_csv->string(), f.time_s, r + 1));
      m.force.push_back(f);
    }
  }
  return m;
}

void IndentationMeasurements::write(const std::filesystem::path& markers_csv,
                                    const std::filesystem::path& force_csv) const {
  pipeline::CsvTable table({"time_s", "marker", "x_mm", "y_mm", "z_mm", "dx_mm", "dy_mm", "dz_mm"});
  std::vector<MarkerMeasurement> sorted = markers;
  std::stable_sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) {
    return a.time_s < b.time_s || (a.time_s == b.time_s && a.marker < b.marker);
  });
  for (const auto& s : sorted) {
    const Eigen::Vector3d x = reference_position_mm.at(s.marker) + s.displacement_mm;
    table.add_row({pipeline::format_number(s.time_s), std::to_string(s.marker), fmt::format("{:.5f}", x.x()),
                   fmt::format("{:.5f}", x.y()), fmt::format("{:.5f}", x.z()),
                   fmt::format("{:.5f}", s.displacement_mm.x()), fmt::format("{:.5f}", s.displacement_mm.y()),
                   fmt::format("{:.5f}", s.displacement_mm.z())});
  }
  table.write(markers_csv);
  pipeline::CsvTable f({"time_s", "contact_force_mN"});
  for (const auto& s : force) f.add_row({pipeline::format_number(s.time_s), fmt::format("{:.3f}", s.force_mN)});
  f.write(force_csv);
}

std::vector<int> IndentationMeasurements::marker_ids() const {
  std::set<int> ids;
  for (const auto& s : markers) ids.insert(s.marker);
  return {ids.begin(), ids.end()};
}

std::vector<contact::MarkerDefinition> IndentationMeasurements::marker_definitions() const {
  std::vector<contact::MarkerDefinition> d;
  for (int id : marker_ids()) {
    const auto found = reference_position_mm.find(id);
    PROSTASIM_CHECK(found != reference_position_mm.end(), pipeline::InputError,
                    fmt::format("marker {} has no position (x_mm, y_mm, z_mm) in the measured data; give --markers",
                                id));
    d.push_back({id, found->second});
  }
  return d;
}

double IndentationMeasurements::last_time_s() const {
  double t = 0.0;
  for (const auto& s : markers) t = std::max(t, s.time_s);
  for (const auto& s : force) t = std::max(t, s.time_s);
  return t;
}

void append_marker_samples(std::vector<MarkerMeasurement>& samples,
                           const std::vector<contact::MarkerDefinition>& markers, double end_s,
                           const InstrumentNoise& noise,
                           const std::function<Eigen::Vector3d(int marker_id, double time_s)>& displacement_mm,
                           std::mt19937& random, std::normal_distribution<double>& unit, bool add_noise) {
  for (double t : instrument_sample_times(end_s, noise.marker_interval_s))
    for (const auto& d : markers) {
      MarkerMeasurement s;
      s.marker = d.id;
      s.time_s = t;
      s.displacement_mm = displacement_mm(d.id, t);
      if (add_noise)
        for (int a = 0; a < 3; ++a) s.displacement_mm[a] += noise.marker_sigma_mm * unit(random);
      samples.push_back(s);
    }
}

IndentationMeasurements synthesize_indentation_measurements(const IndentationPrediction& prediction,
                                                const std::vector<contact::MarkerDefinition>& markers,
                                                const InstrumentNoise& noise, unsigned seed, bool add_noise) {
  IndentationMeasurements m;
  std::mt19937 random(seed);
  std::normal_distribution<double> unit(0.0, 1.0);
  const double end = prediction.time_s.back();
  for (const auto& d : markers) m.reference_position_mm[d.id] = d.position_mm;
  append_marker_samples(m.markers, markers, end, noise, [&](int id, double t) {
    return prediction.displacement_at(prediction.marker_index(id), t);
  }, random, unit, add_noise);
  for (double t : instrument_sample_times(end, noise.force_interval_s)) {
    ForceMeasurement f{t, prediction.force_at(t)};
    if (add_noise) f.force_mN += noise.force_sigma_mN * unit(random);
    m.force.push_back(f);
  }
  return m;
}

Observations make_indentation_observations(const IndentationMeasurements& measured, const InstrumentNoise& noise) {
  Observations o;
  const std::size_t rows = 3 * measured.markers.size() + measured.force.size();
  o.values.resize(static_cast<Eigen::Index>(rows));
  o.sigma.resize(static_cast<Eigen::Index>(rows));
  Eigen::Index r = 0;
  for (const auto& s : measured.markers)
    for (int a = 0; a < 3; ++a, ++r) {
      o.values[r] = s.displacement_mm[a];
      o.sigma[r] = noise.marker_sigma_mm;
      o.group.push_back(s.marker);
      o.labels.push_back(fmt::format("marker {} d{}_mm at {} s", s.marker, "xyz"[a], s.time_s));
      o.channel.emplace_back("markers");
    }
  const double end = measured.force.empty() ? 1.0 : measured.force.back().time_s;
  for (const auto& f : measured.force) {
    o.values[r] = f.force_mN;
    o.sigma[r] = noise.force_sigma_mN;
    const int block = std::min(4, static_cast<int>(std::floor(5.0 * f.time_s / std::max(end, 1e-9))));
    o.group.push_back(-1 - block);
    o.labels.push_back(fmt::format("contact_force_mN at {} s", f.time_s));
    o.channel.emplace_back("force");
    ++r;
  }
  return o;
}

Eigen::VectorXd predicted_indentation_observations(const IndentationPrediction& p, const IndentationMeasurements& measured) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(3 * measured.markers.size() + measured.force.size()));
  Eigen::Index r = 0;
  std::map<int, std::size_t> index;
  for (const auto& s : measured.markers) {
    auto it = index.find(s.marker);
    if (it == index.end()) it = index.emplace(s.marker, p.marker_index(s.marker)).first;
    v.segment<3>(r) = p.displacement_at(it->second, s.time_s);
    r += 3;
  }
  for (const auto& f : measured.force) v[r++] = p.force_at(f.time_s);
  return v;
}

IndentationSignal indentation_signal(const IndentationPrediction& with_effect, const IndentationPrediction& without,
                           const IndentationMeasurements& sampling, const InstrumentNoise& noise) {
  IndentationSignal s;
  const Eigen::VectorXd a = predicted_indentation_observations(with_effect, sampling);
  const Eigen::VectorXd b = predicted_indentation_observations(without, sampling);
  const Eigen::Index marker_rows = static_cast<Eigen::Index>(3 * sampling.markers.size());
  const Eigen::VectorXd dm = (a - b).head(marker_rows);
  const Eigen::VectorXd df = (a - b).tail(a.size() - marker_rows);
  s.marker_rms_mm = marker_rows ? std::sqrt(dm.squaredNorm() / static_cast<double>(marker_rows)) : 0.0;
  for (Eigen::Index r = 0; r + 2 < marker_rows; r += 3) s.marker_max_mm = std::max(s.marker_max_mm, dm.segment<3>(r).norm());
  s.marker_snr = s.marker_rms_mm / noise.marker_sigma_mm;
  s.force_rms_mN = df.size() ? std::sqrt(df.squaredNorm() / static_cast<double>(df.size())) : 0.0;
  s.force_snr = s.force_rms_mN / noise.force_sigma_mN;
  s.noncentrality = dm.squaredNorm() / (noise.marker_sigma_mm * noise.marker_sigma_mm) +
                    df.squaredNorm() / (noise.force_sigma_mN * noise.force_sigma_mN);
  // One snapshot: the markers at the last measured time.
  double last = 0.0, sum = 0.0;
  int count = 0;
  for (const auto& m : sampling.markers) last = std::max(last, m.time_s);
  for (std::size_t i = 0; i < sampling.markers.size(); ++i)
    if (sampling.markers[i].time_s == last) {
      sum += dm.segment<3>(static_cast<Eigen::Index>(3 * i)).squaredNorm();
      count += 3;
    }
  s.final_snapshot_snr = count ? std::sqrt(sum / count) / noise.marker_sigma_mm : 0.0;
  return s;
}

nlohmann::json to_json(const IndentationSignal& s) {
  return {{"marker_rms_mm", s.marker_rms_mm},   {"marker_max_mm", s.marker_max_mm},
          {"marker_snr", s.marker_snr},         {"force_rms_mN", s.force_rms_mN},
          {"force_snr", s.force_snr},           {"noncentrality", s.noncentrality},
          {"final_snapshot_marker_snr", s.final_snapshot_snr}};
}

}  // namespace prostasim::diagnosis
