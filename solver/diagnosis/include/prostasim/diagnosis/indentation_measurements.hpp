#pragma once
// Measured indentation data as the instruments deliver it, and the bridge to the diagnosis:
//   markers.csv  time_s, marker, x_mm, y_mm, z_mm, dx_mm, dy_mm, dz_mm  (camera tracking)
//   force.csv    time_s, contact_force_mN                              (the guide's load cell)
// Synthetic measurements (prostasim-twin) are predictions plus Gaussian noise of that size.
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/contact/marker_embedding.hpp"
#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/diagnosis/indentation_forward.hpp"
#include "prostasim/diagnosis/instrument_noise.hpp"

namespace prostasim::diagnosis {

struct MarkerMeasurement {
  int marker = 0;
  double time_s = 0.0;
  Eigen::Vector3d displacement_mm = Eigen::Vector3d::Zero();
};
struct ForceMeasurement {
  double time_s = 0.0;
  double force_mN = 0.0;
};

struct IndentationMeasurements {
  std::vector<MarkerMeasurement> markers;
  std::vector<ForceMeasurement> force;
  std::map<int, Eigen::Vector3d> reference_position_mm;  // x - dx (undeformed marker positions)

  // InputError naming the file: missing columns, columns in other units (dx_cm, force_N, time_ms,
  // ...), non-numbers, decreasing time per marker, inconsistent reference positions.
  static IndentationMeasurements read(const std::filesystem::path& markers_csv,
                                      const std::optional<std::filesystem::path>& force_csv);
  void write(const std::filesystem::path& markers_csv, const std::filesystem::path& force_csv) const;
  std::vector<int> marker_ids() const;
  std::vector<contact::MarkerDefinition> marker_definitions() const;
  double last_time_s() const;
};

// The camera's samples of markers displaced by displacement_mm(id, t): every marker_interval_s
// from 0 to end_s (time-major, markers in order), plus Gaussian noise of marker_sigma_mm per axis
// drawn from `unit` and `random` when add_noise (both experiments' synthetic data use it, so one
// noise stream serves all their instruments in turn).
void append_marker_samples(std::vector<MarkerMeasurement>& samples,
                           const std::vector<contact::MarkerDefinition>& markers, double end_s,
                           const InstrumentNoise& noise,
                           const std::function<Eigen::Vector3d(int marker_id, double time_s)>& displacement_mm,
                           std::mt19937& random, std::normal_distribution<double>& unit, bool add_noise);

// Samples a prediction like the instruments: markers every marker_interval_s, force every
// force_interval_s, from 0 to the prediction's end, plus Gaussian noise (seeded mt19937).
IndentationMeasurements synthesize_indentation_measurements(const IndentationPrediction& prediction,
                                                const std::vector<contact::MarkerDefinition>& markers,
                                                const InstrumentNoise& noise, unsigned seed, bool add_noise = true);

// The observation vector of the measurements (marker rows dx, dy, dz; then force rows), their
// noise, and held-out groups: marker id for marker rows, force samples in five time blocks of
// their own (negative groups), so leave-one-group-out predicts a marker or a stretch of force.
Observations make_indentation_observations(const IndentationMeasurements& measured, const InstrumentNoise& noise);
// The same rows from a prediction (interpolated at the measured times).
Eigen::VectorXd predicted_indentation_observations(const IndentationPrediction& prediction,
                                       const IndentationMeasurements& measured);

// Signal to noise of an effect: the difference between two predictions sampled as the
// instruments would (no noise), over the noise.
struct IndentationSignal {
  double marker_rms_mm = 0.0;       // RMS over marker components and samples
  double marker_max_mm = 0.0;       // largest marker vector difference
  double marker_snr = 0.0;          // marker_rms_mm / marker_sigma_mm
  double force_rms_mN = 0.0;
  double force_snr = 0.0;           // force_rms_mN / force_sigma_mN
  double noncentrality = 0.0;       // sum over all observations of (difference / sigma)^2
  double final_snapshot_snr = 0.0;  // markers at the last sample only (one camera snapshot)
};
IndentationSignal indentation_signal(const IndentationPrediction& with_effect, const IndentationPrediction& without,
                           const IndentationMeasurements& sampling, const InstrumentNoise& noise);
nlohmann::json to_json(const IndentationSignal& signal);

}  // namespace prostasim::diagnosis
