#include "prostasim/diagnosis/comparison.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "prostasim/diagnosis/instrument_noise.hpp"
#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::diagnosis {
namespace {

Eigen::Vector3d interpolate_displacement(const std::vector<MarkerSample>& series, double time_s) {
  if (time_s <= series.front().time_s) return series.front().displacement_mm;
  if (time_s >= series.back().time_s) return series.back().displacement_mm;
  const auto upper = std::lower_bound(
      series.begin(), series.end(), time_s,
      [](const MarkerSample& sample, double t) { return sample.time_s < t; });
  const auto lower = upper - 1;
  const double span = upper->time_s - lower->time_s;
  const double w = span > 0 ? (time_s - lower->time_s) / span : 1.0;
  return (1.0 - w) * lower->displacement_mm + w * upper->displacement_mm;
}

struct MarkerErrors {
  std::vector<MarkerError> markers;
  double rmse_mm = 0.0;
};

MarkerErrors errors_at(const MarkerTracks& simulated, const MarkerTracks& measured,
                       double time_s, bool use_time) {
  MarkerErrors out;
  double sum_squares = 0.0;
  for (const auto& [marker, measured_series] : measured.samples_by_marker) {
    const auto& simulated_series = simulated.samples_by_marker.at(marker);
    MarkerError error;
    error.marker = marker;
    error.measured_mm = use_time ? interpolate_displacement(measured_series, time_s)
                                 : measured_series.back().displacement_mm;
    error.simulated_mm = use_time ? interpolate_displacement(simulated_series, time_s)
                                  : simulated_series.back().displacement_mm;
    error.absolute_error_mm = (error.simulated_mm - error.measured_mm).norm();
    for (const MarkerTracks* tracks : {&simulated, &measured}) {
      const auto found = tracks->reference_position_mm.find(marker);
      if (!error.has_position && found != tracks->reference_position_mm.end()) {
        error.has_position = true;
        error.reference_position_mm = found->second;
      }
    }
    sum_squares += error.absolute_error_mm * error.absolute_error_mm;
    out.markers.push_back(error);
  }
  out.rmse_mm = std::sqrt(sum_squares / static_cast<double>(out.markers.size()));
  return out;
}

Eigen::Vector3d read_vector(const pipeline::CsvTable& table, std::size_t row, const char* x, const char* y,
                            const char* z) {
  return {table.number(row, x), table.number(row, y), table.number(row, z)};
}
}  // namespace

namespace {
// time_s is optional in compare's files, so a time column in another unit (time_ms) would be
// ignored and every sample taken at t = 0: refuse it, naming the column and time_s.
void refuse_time_in_other_units(const pipeline::CsvTable& table) {
  for (const std::string& column : table.columns())
    if (column != "time_s" && (column == "time" || column.rfind("time_", 0) == 0)) require_unit_columns(table, {"time_s"});
}
}  // namespace

std::vector<MarkerRow> read_marker_rows(const std::filesystem::path& path, bool time_required) {
  const pipeline::CsvTable table = pipeline::CsvTable::read(path);
  refuse_time_in_other_units(table);
  require_unit_columns(table, {"marker", "dx_mm", "dy_mm", "dz_mm"});
  if (time_required) require_unit_columns(table, {"time_s"});
  const bool has_time = table.has_column("time_s");
  const bool positions = table.has_column("x_mm") || table.has_column("y_mm") || table.has_column("z_mm");
  if (positions) require_unit_columns(table, {"x_mm", "y_mm", "z_mm"});
  std::map<int, double> last_time;
  std::map<int, Eigen::Vector3d> reference;
  std::vector<MarkerRow> rows;
  for (std::size_t r = 0; r < table.row_count(); ++r) {
    MarkerRow row;
    row.marker = static_cast<int>(table.integer(r, "marker"));
    row.displacement_mm = read_vector(table, r, "dx_mm", "dy_mm", "dz_mm");
    if (has_time) {
      const double t = table.number(r, "time_s");
      const auto previous = last_time.find(row.marker);
      PROSTASIM_CHECK(previous == last_time.end() || t > previous->second, pipeline::InputError,
                      fmt::format("{}: marker {}: time_s {} does not increase (row {})", path.string(), row.marker, t,
                                  r + 1));
      last_time[row.marker] = t;
      row.time_s = t;
    }
    if (positions) {
      row.position_mm = read_vector(table, r, "x_mm", "y_mm", "z_mm");
      const Eigen::Vector3d x0 = *row.position_mm - row.displacement_mm;
      const auto known = reference.find(row.marker);
      if (known == reference.end()) {
        reference[row.marker] = x0;
      } else {
        PROSTASIM_CHECK((known->second - x0).norm() < 1e-3, pipeline::InputError,
                        fmt::format("{}: marker {}: x - dx changes between rows ({:.4f} mm at row {}); positions "
                                    "and displacements disagree",
                                    path.string(), row.marker, (known->second - x0).norm(), r + 1));
      }
    }
    rows.push_back(row);
  }
  PROSTASIM_CHECK(!rows.empty(), pipeline::InputError, fmt::format("{}: no marker samples", path.string()));
  return rows;
}

std::vector<TipRow> read_tip_rows(const std::filesystem::path& path, bool time_required) {
  const pipeline::CsvTable table = pipeline::CsvTable::read(path);
  refuse_time_in_other_units(table);
  require_unit_columns(table, {"depth_mm", "x_mm", "y_mm", "z_mm"});
  if (time_required) require_unit_columns(table, {"time_s"});
  const bool has_time = table.has_column("time_s");
  std::vector<TipRow> rows;
  for (std::size_t r = 0; r < table.row_count(); ++r) {
    TipRow row;
    row.depth_mm = table.number(r, "depth_mm");
    row.position_mm = read_vector(table, r, "x_mm", "y_mm", "z_mm");
    if (has_time) row.time_s = table.number(r, "time_s");
    if (!rows.empty()) {
      PROSTASIM_CHECK(!has_time || *row.time_s > *rows.back().time_s, pipeline::InputError,
                      fmt::format("{}: time_s {} does not increase (row {})", path.string(), *row.time_s, r + 1));
      PROSTASIM_CHECK(row.depth_mm >= rows.back().depth_mm, pipeline::InputError,
                      fmt::format("{}: depth_mm {} decreases (row {}): a retraction is not an insertion",
                                  path.string(), row.depth_mm, r + 1));
    }
    PROSTASIM_CHECK(row.time_s.value_or(0.0) >= 0.0 && row.depth_mm >= 0.0, pipeline::InputError,
                    fmt::format("{}: negative time_s or depth_mm (row {})", path.string(), r + 1));
    rows.push_back(row);
  }
  PROSTASIM_CHECK(!rows.empty(), pipeline::InputError, fmt::format("{}: no tip samples", path.string()));
  return rows;
}

MarkerTracks MarkerTracks::read_csv(const std::filesystem::path& path) {
  MarkerTracks tracks;
  const std::vector<MarkerRow> rows = read_marker_rows(path, false);
  tracks.has_time = rows.front().time_s.has_value();
  for (const MarkerRow& row : rows) {
    auto& series = tracks.samples_by_marker[row.marker];
    if (series.empty() && row.position_mm) tracks.reference_position_mm[row.marker] = *row.position_mm - row.displacement_mm;
    series.push_back({row.time_s.value_or(0.0), row.displacement_mm});
  }
  return tracks;
}

MarkerComparison compare_markers(const MarkerTracks& simulated, const MarkerTracks& measured,
                                 const std::string& simulated_name,
                                 const std::string& measured_name) {
  std::set<int> only_simulated, only_measured;
  for (const auto& entry : simulated.samples_by_marker)
    if (!measured.samples_by_marker.count(entry.first)) only_simulated.insert(entry.first);
  for (const auto& entry : measured.samples_by_marker)
    if (!simulated.samples_by_marker.count(entry.first)) only_measured.insert(entry.first);
  PROSTASIM_CHECK(only_simulated.empty() && only_measured.empty(), pipeline::InputError,
                  fmt::format("marker ids differ: only in {}: [{}]; only in {}: [{}]",
                              simulated_name, fmt::join(only_simulated, ", "), measured_name,
                              fmt::join(only_measured, ", ")));
  PROSTASIM_CHECK(!measured.samples_by_marker.empty(), pipeline::InputError,
                  fmt::format("{}: no markers", measured_name));

  const bool use_time = simulated.has_time && measured.has_time;
  MarkerComparison comparison;
  if (use_time) {
    std::set<double> times;
    for (const auto& entry : measured.samples_by_marker)
      for (const auto& sample : entry.second) times.insert(sample.time_s);
    for (double t : times) comparison.rmse_over_time.emplace_back(t, errors_at(simulated, measured, t, true).rmse_mm);
    comparison.time_s = *times.rbegin();
  } else {
    comparison.time_s = simulated.has_time
                            ? simulated.samples_by_marker.begin()->second.back().time_s
                            : 0.0;
  }
  MarkerErrors final_errors = errors_at(simulated, measured, comparison.time_s, use_time);
  comparison.markers = std::move(final_errors.markers);
  comparison.rmse_mm = final_errors.rmse_mm;
  for (const auto& error : comparison.markers) {
    if (error.absolute_error_mm >= comparison.max_error_mm) {
      comparison.max_error_mm = error.absolute_error_mm;
      comparison.max_error_marker = error.marker;
    }
  }
  return comparison;
}

TipTrajectory TipTrajectory::read_csv(const std::filesystem::path& path) {
  TipTrajectory trajectory;
  const std::vector<TipRow> rows = read_tip_rows(path, false);
  for (std::size_t row = 0; row < rows.size(); ++row) {
    PROSTASIM_CHECK(trajectory.depth_mm.empty() || rows[row].depth_mm >= trajectory.depth_mm.back(), pipeline::InputError,
                    fmt::format("{}: depth_mm must not decrease (row {})", path.string(), row + 1));
    // A tip that moves without going deeper (crossing the gap to the tissue at depth 0, or held)
    // has one place on the path in tissue: where it goes on from, the last row at that depth.
    if (!trajectory.depth_mm.empty() && rows[row].depth_mm == trajectory.depth_mm.back()) {
      trajectory.position_mm.back() = rows[row].position_mm;
      continue;
    }
    trajectory.depth_mm.push_back(rows[row].depth_mm);
    trajectory.position_mm.push_back(rows[row].position_mm);
  }
  return trajectory;
}

void TipErrorTally::add(double depth, const Eigen::Vector3d& predicted_minus_measured_mm) {
  const double error = predicted_minus_measured_mm.norm();
  depth_mm.push_back(depth);
  error_mm.push_back(error);
  sum_squares_mm2_ += error * error;
  if (error > peak_error_mm) {
    peak_error_mm = error;
    peak_error_depth_mm = depth;
  }
}

double TipErrorTally::rmse_mm() const {
  return error_mm.empty() ? 0.0 : std::sqrt(sum_squares_mm2_ / static_cast<double>(error_mm.size()));
}

TipComparison compare_tips(const TipTrajectory& simulated, const TipTrajectory& measured) {
  PROSTASIM_CHECK(simulated.depth_mm.size() >= 2, pipeline::InputError,
                  "simulated tip trajectory needs at least two depths");
  const double tolerance = 1e-9;
  TipComparison comparison;
  TipErrorTally tally;
  for (std::size_t i = 0; i < measured.depth_mm.size(); ++i) {
    const double depth = measured.depth_mm[i];
    PROSTASIM_CHECK(depth >= simulated.depth_mm.front() - tolerance &&
                        depth <= simulated.depth_mm.back() + tolerance,
                    pipeline::InputError,
                    fmt::format("measured tip depth {} mm is outside the simulated range {}..{} mm",
                                depth, simulated.depth_mm.front(), simulated.depth_mm.back()));
    const auto upper_it = std::lower_bound(simulated.depth_mm.begin(), simulated.depth_mm.end(),
                                           depth - tolerance);
    std::size_t upper = static_cast<std::size_t>(upper_it - simulated.depth_mm.begin());
    upper = std::clamp<std::size_t>(upper, 1, simulated.depth_mm.size() - 1);
    const std::size_t lower = upper - 1;
    const double span = simulated.depth_mm[upper] - simulated.depth_mm[lower];
    const double w = std::clamp((depth - simulated.depth_mm[lower]) / span, 0.0, 1.0);
    const Eigen::Vector3d position =
        (1.0 - w) * simulated.position_mm[lower] + w * simulated.position_mm[upper];
    comparison.simulated_mm.push_back(position);
    comparison.measured_mm.push_back(measured.position_mm[i]);
    tally.add(depth, position - measured.position_mm[i]);
  }
  comparison.rmse_mm = tally.rmse_mm();
  comparison.peak_error_mm = tally.peak_error_mm;
  comparison.peak_error_depth_mm = tally.peak_error_depth_mm;
  comparison.depth_mm = std::move(tally.depth_mm);
  comparison.error_mm = std::move(tally.error_mm);
  return comparison;
}

namespace {
nlohmann::json vector_json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }
}  // namespace

nlohmann::json to_json(const MarkerComparison& comparison) {
  nlohmann::json markers = nlohmann::json::array();
  for (const auto& error : comparison.markers) {
    markers.push_back({{"marker", error.marker},
                       {"simulated_displacement_mm", vector_json(error.simulated_mm)},
                       {"measured_displacement_mm", vector_json(error.measured_mm)},
                       {"absolute_error_mm", error.absolute_error_mm}});
    if (error.has_position)
      markers.back()["reference_position_mm"] = vector_json(error.reference_position_mm);
  }
  nlohmann::json over_time = nlohmann::json::array();
  for (const auto& [t, rmse] : comparison.rmse_over_time)
    over_time.push_back({{"time_s", t}, {"rmse_mm", rmse}});
  return {{"kind", "markers"},
          {"time_s", comparison.time_s},
          {"rmse_mm", comparison.rmse_mm},
          {"max_error_mm", comparison.max_error_mm},
          {"max_error_marker", comparison.max_error_marker},
          {"markers", markers},
          {"rmse_over_time", over_time}};
}

nlohmann::json to_json(const TipComparison& comparison) {
  nlohmann::json samples = nlohmann::json::array();
  for (std::size_t i = 0; i < comparison.depth_mm.size(); ++i) {
    samples.push_back({{"depth_mm", comparison.depth_mm[i]},
                       {"simulated_mm", vector_json(comparison.simulated_mm[i])},
                       {"measured_mm", vector_json(comparison.measured_mm[i])},
                       {"error_mm", comparison.error_mm[i]}});
  }
  return {{"kind", "tip"},
          {"rmse_mm", comparison.rmse_mm},
          {"peak_error_mm", comparison.peak_error_mm},
          {"peak_error_depth_mm", comparison.peak_error_depth_mm},
          {"samples", samples}};
}

std::string format_table(const MarkerComparison& comparison) {
  std::string out = fmt::format("marker displacements at t = {} s\n", comparison.time_s);
  out += fmt::format("{:>6} {:>28} {:>28} {:>10}\n", "marker", "simulated (dx, dy, dz) mm",
                     "measured (dx, dy, dz) mm", "error mm");
  for (const auto& e : comparison.markers) {
    out += fmt::format("{:>6} {:>8.3f} {:>8.3f} {:>8.3f}   {:>8.3f} {:>8.3f} {:>8.3f}   {:>10.3f}\n",
                       e.marker, e.simulated_mm.x(), e.simulated_mm.y(), e.simulated_mm.z(),
                       e.measured_mm.x(), e.measured_mm.y(), e.measured_mm.z(),
                       e.absolute_error_mm);
  }
  out += fmt::format("RMSE {:.3f} mm; maximum {:.3f} mm at marker {}\n", comparison.rmse_mm,
                     comparison.max_error_mm, comparison.max_error_marker);
  return out;
}

std::string format_table(const TipComparison& comparison) {
  std::string out = fmt::format("{:>9} {:>10}\n", "depth mm", "error mm");
  for (std::size_t i = 0; i < comparison.depth_mm.size(); ++i)
    out += fmt::format("{:>9.2f} {:>10.3f}\n", comparison.depth_mm[i], comparison.error_mm[i]);
  out += fmt::format("RMSE {:.3f} mm; peak {:.3f} mm at depth {:.1f} mm\n", comparison.rmse_mm,
                     comparison.peak_error_mm, comparison.peak_error_depth_mm);
  return out;
}

}  // namespace prostasim::diagnosis
