#pragma once
// Measured needle-insertion data as the instruments deliver it, and the bridge to the diagnosis:
//   tip.csv                time_s, depth_mm, x_mm, y_mm, z_mm   (ultrasound tip tracking; depth
//                          from the insertion device; extra columns are allowed and ignored)
//   insertion_markers.csv  time_s, marker, x_mm, y_mm, z_mm, dx_mm, dy_mm, dz_mm (camera, during
//                          the insertion; optional)
//   needle_force.csv       time_s, axial_force_mN (the insertion device's axial load cell; optional)
// Synthetic measurements (prostasim-twin) are the forward model's tip and markers plus Gaussian
// noise of the instruments' size (data/instruments.json). Only samples with the tip in the
// tissue (depth > 0) are kept: the ultrasound sees the tip in tissue only.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/diagnosis/indentation_measurements.hpp"
#include "prostasim/diagnosis/insertion_forward.hpp"

namespace prostasim::diagnosis {

struct TipMeasurement {
  double time_s = 0.0;
  double depth_mm = 0.0;
  Eigen::Vector3d tip_mm = Eigen::Vector3d::Zero();
};

struct InsertionMeasurements {
  std::vector<TipMeasurement> tip;
  IndentationMeasurements markers;  // markers only (no force); empty when not measured
  std::vector<ForceMeasurement> force;  // axial force of the insertion device; empty when not measured
  std::string tip_source = "<memory>";

  // InputError naming the file: missing columns, columns in other units (x_cm, depth_in, time_ms),
  // non-numbers, time or depth not increasing.
  static InsertionMeasurements read(const std::filesystem::path& tip_csv,
                                    const std::optional<std::filesystem::path>& markers_csv,
                                    const std::optional<std::filesystem::path>& force_csv = std::nullopt);
  void write(const std::filesystem::path& tip_csv, const std::optional<std::filesystem::path>& markers_csv,
             const std::optional<std::filesystem::path>& force_csv = std::nullopt) const;
  bool has_markers() const { return !markers.markers.empty(); }
  double last_time_s() const;
};

// Samples like the instruments: tip every tip_interval_s while depth > 0, markers every
// marker_interval_s (when with_markers), plus Gaussian noise (seeded mt19937).
InsertionMeasurements synthesize_insertion_measurements(const InsertionPrediction& prediction,
                                                        const std::vector<contact::MarkerDefinition>& markers,
                                                        const InstrumentNoise& noise, unsigned seed, bool add_noise,
                                                        bool with_markers, bool with_force = false);

// The measurements checked against the scenario (InputError naming the file): depths beyond
// the scenario's insertion depth, depths that disagree with the device's depth at that time
// (another unit, speed or start), times beyond the scenario, fewer than min_tip_samples tip
// samples, markers the forward model does not have.
void check_insertion_measurements(const InsertionMeasurements& measured, const InsertionPrediction& baseline,
                                  int min_tip_samples = 10);

// Observation vector: tip rows x, y, z per sample, then marker rows dx, dy, dz, then force rows. Held-out groups
// are the sample's time index (tip and markers of one instant share it), so the
// fit_prefix_predict_rest scheme fits the first part of the insertion and predicts the rest.
Observations make_insertion_observations(const InsertionMeasurements& measured, const InstrumentNoise& noise);
Eigen::VectorXd predicted_insertion_observations(const InsertionPrediction& prediction,
                                                 const InsertionMeasurements& measured);

// The tip gap: per sample the distance between measured and predicted tip, RMSE (of the 3-D
// distance), peak and its depth; markers' RMSE per component when measured.
struct InsertionErrors {
  std::vector<double> depth_mm;
  std::vector<double> tip_error_mm;   // |measured - predicted|
  std::vector<double> lateral_mm;     // predicted - measured, per sample: x, y, z
  double tip_rmse_mm = 0.0;           // sqrt(mean |e|^2)
  double tip_peak_mm = 0.0;
  double tip_peak_depth_mm = 0.0;
  double marker_rms_mm = 0.0;         // per component; 0 without markers
  double force_rms_mN = 0.0;          // axial force; 0 without force data
  double tip_noise_rmse_mm = 0.0;     // what noise alone gives: sqrt(3) sigma
  double chi_square = 0.0;            // all rows
  int observations = 0;
};
InsertionErrors insertion_errors(const InsertionMeasurements& measured, const InsertionPrediction& prediction,
                                 const InstrumentNoise& noise);
nlohmann::json to_json(const InsertionErrors& errors);

// The signature of an effect sampled as measured, over the noise.
struct InsertionSignal {
  double tip_rms_mm = 0.0;     // RMS over tip components and samples
  double tip_max_mm = 0.0;     // largest tip vector difference
  double tip_snr = 0.0;        // tip_rms_mm / tip sigma
  double marker_rms_mm = 0.0;
  double marker_max_mm = 0.0;
  double marker_snr = 0.0;
  double force_rms_mN = 0.0;
  double force_snr = 0.0;
  double noncentrality = 0.0;  // sum over all rows of (difference / sigma)^2
};
InsertionSignal insertion_signal(const InsertionPrediction& with_effect, const InsertionPrediction& without,
                                 const InsertionMeasurements& sampling, const InstrumentNoise& noise);
nlohmann::json to_json(const InsertionSignal& signal);

// The scenario file with the needle effects of `values` written in (kappa_bevel_per_mm of the
// scenario + delta, shaft_friction_mN_per_mm), so simulate/twin/diagnose rerun the corrected needle.
std::filesystem::path write_corrected_scenario(const std::filesystem::path& scenario_file, const EffectValues& values,
                                               const std::vector<EffectSpec>& specs,
                                               const std::filesystem::path& out_file);

}  // namespace prostasim::diagnosis
