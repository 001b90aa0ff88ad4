#include "prostasim/diagnosis/instrument_noise.hpp"

#include <cmath>

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::diagnosis {
namespace {

// A column that carries the expected quantity in another unit, e.g. "dx_cm" for "dx_mm".
void refuse_other_units(const pipeline::CsvTable& table, const std::string& wanted) {
  if (table.has_column(wanted)) return;
  const auto underscore = wanted.rfind('_');
  if (underscore == std::string::npos) return;
  const std::string stem = wanted.substr(0, underscore);
  for (const std::string& column : table.columns()) {
    const bool same_stem = column == stem || (column.rfind(stem + "_", 0) == 0 &&
                                              column.find('_', stem.size() + 1) == std::string::npos);
    PROSTASIM_CHECK(!same_stem, pipeline::InputError,
                    fmt::format("{}: unit mismatch: column \"{}\" where \"{}\" ({}) is expected; convert "
                                "the file to the expected unit",
                                table.source(), column, wanted, wanted.substr(underscore + 1)));
  }
}

double positive(const nlohmann::json& j, const std::string& key, const std::string& where) {
  PROSTASIM_CHECK(j.is_object() && j.contains(key) && j.at(key).is_number(), pipeline::InputError,
                  fmt::format("{}: missing number \"{}\"", where, key));
  const double v = j.at(key).get<double>();
  PROSTASIM_CHECK(std::isfinite(v) && v > 0.0, pipeline::InputError, fmt::format("{}: \"{}\" must be positive", where, key));
  return v;
}

}  // namespace

void require_unit_columns(const pipeline::CsvTable& table, const std::vector<std::string>& columns) {
  for (const auto& c : columns) refuse_other_units(table, c);
  table.require_columns(columns);
}

InstrumentNoise read_instrument_noise(const std::filesystem::path& path) {
  const nlohmann::json j = pipeline::read_json_file(path);
  const std::string where = path.string();
  InstrumentNoise noise;
  noise.source = where;
  PROSTASIM_CHECK(j.is_object(), pipeline::InputError, where + ": expected a JSON object");
  for (const char* key : {"camera_marker_tracking", "ultrasound_tip_tracking", "load_cell"})
    PROSTASIM_CHECK(j.contains(key), pipeline::InputError, fmt::format("{}: missing instrument \"{}\"", where, key));
  noise.marker_sigma_mm = positive(j["camera_marker_tracking"], "sigma_mm_per_axis", where + " camera_marker_tracking");
  noise.marker_interval_s = positive(j["camera_marker_tracking"], "sample_interval_s", where + " camera_marker_tracking");
  noise.tip_sigma_mm = positive(j["ultrasound_tip_tracking"], "sigma_mm_per_axis", where + " ultrasound_tip_tracking");
  noise.tip_interval_s = positive(j["ultrasound_tip_tracking"], "sample_interval_s", where + " ultrasound_tip_tracking");
  noise.force_sigma_mN = positive(j["load_cell"], "sigma_mN", where + " load_cell");
  noise.force_interval_s = positive(j["load_cell"], "sample_interval_s", where + " load_cell");
  return noise;
}

nlohmann::json to_json(const InstrumentNoise& n) {
  return {{"marker_sigma_mm_per_axis", n.marker_sigma_mm}, {"tip_sigma_mm_per_axis", n.tip_sigma_mm},
          {"force_sigma_mN", n.force_sigma_mN},          {"marker_interval_s", n.marker_interval_s},
          {"force_interval_s", n.force_interval_s},      {"tip_interval_s", n.tip_interval_s},
          {"source", n.source}};
}

std::vector<double> instrument_sample_times(double end_s, double interval_s) {
  std::vector<double> times;
  const int n = static_cast<int>(std::floor(end_s / interval_s + 1e-9));
  for (int k = 0; k <= n; ++k) times.push_back(k * interval_s);
  return times;
}

}  // namespace prostasim::diagnosis
