#pragma once
// What the instruments deliver, whatever the experiment: their noise and sample intervals
// (data/instruments.json: camera marker tracking, ultrasound tip tracking, load cells), the
// times they sample at, and the columns of their CSV files checked with their units.
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace prostasim::pipeline {
class CsvTable;
}  // namespace prostasim::pipeline

namespace prostasim::diagnosis {

// InputError naming the file: a column missing, or present in another unit ("dx_cm", "dx" for
// "dx_mm": "unit mismatch").
void require_unit_columns(const pipeline::CsvTable& table, const std::vector<std::string>& columns);

struct InstrumentNoise {
  double marker_sigma_mm = 0.08;    // camera marker tracking, per axis
  double tip_sigma_mm = 0.1;        // ultrasound needle-tip tracking, per axis
  double force_sigma_mN = 20.0;     // load cell
  double marker_interval_s = 0.5;   // camera sample interval
  double force_interval_s = 0.5;    // load-cell sample interval
  double tip_interval_s = 0.5;      // ultrasound tip sample interval
  std::string source = "defaults";
};
// InputError naming the file and key on a missing or non-positive value.
InstrumentNoise read_instrument_noise(const std::filesystem::path& path);
nlohmann::json to_json(const InstrumentNoise& noise);

// Sample times 0, interval_s, 2 interval_s, ... up to end_s (an instrument's clock).
std::vector<double> instrument_sample_times(double end_s, double interval_s);

}  // namespace prostasim::diagnosis
