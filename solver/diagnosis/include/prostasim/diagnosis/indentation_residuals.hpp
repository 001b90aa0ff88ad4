#pragma once
// Where and how simulation and measurement disagree, before any effect is named: per marker and
// per time, the direction of the residual (along the guide travel or transversal), how it grows
// with the guide depth (linear or faster), drift during the hold, its spatial pattern (near the
// contact, the phantom's outer boundary, the prostate-rectal interface), and the chi-square of
// the whole residual against the instrument noise.
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/diagnosis/indentation_forward.hpp"
#include "prostasim/diagnosis/indentation_measurements.hpp"

namespace prostasim::diagnosis {

// Geometry the spatial pattern refers to, per marker.
struct ResidualContext {
  Eigen::Vector3d travel_direction = Eigen::Vector3d::UnitY();
  double push_end_s = 0.0;  // the guide stops moving here; later samples are the hold
  std::map<int, double> distance_to_contact_mm;    // to the lumen point the guide touches first
  std::map<int, double> distance_to_boundary_mm;   // to the nearest "outer_boundary" node
  std::map<int, double> distance_to_interface_mm;  // to the nearest prostate-rectal interface node
};

// From the forward model's case (places the guide to find the first contact point).
ResidualContext make_residual_context(const IndentationForward& forward);

struct MarkerResidual {
  int marker = 0;
  int samples = 0;
  double rms_mm = 0.0;          // RMS of the residual vector length over time
  double final_mm = 0.0;        // residual vector length at the last sample
  Eigen::Vector3d final_residual_mm = Eigen::Vector3d::Zero();
  double along_rms_mm = 0.0;    // RMS of the component along the guide travel
  double transversal_rms_mm = 0.0;
  double chi_square = 0.0;      // sum of squared per-axis residuals over sigma^2
};

struct IndentationResidualAnalysis {
  int observations = 0;
  double chi_square = 0.0;
  double p_value = 1.0;          // chi-square test against the noise (dof = observations)
  double marker_chi_square = 0.0;
  int marker_observations = 0;
  double force_chi_square = 0.0;
  int force_observations = 0;
  double marker_rms_mm = 0.0;    // RMS of the marker displacement error, per axis
  double marker_vector_rmse_mm = 0.0;  // RMSE of the residual vector length (as prostasim-compare)
  double noise_rms_mm = 0.0;     // the per-axis noise sigma
  double force_rms_mN = 0.0;
  std::vector<MarkerResidual> markers;
  std::vector<double> time_s;            // marker sample times
  std::vector<double> rms_over_time_mm;  // vector RMSE over markers at each time
  std::vector<double> force_time_s, force_residual_mN;
  double along_fraction = 0.0;   // share of the residual energy along the travel direction
  // Residual length against depth during the push: |r| ~ depth^growth_exponent (1 linear, 2 quadratic).
  double growth_exponent = 0.0;
  bool growth_fitted = false;
  double hold_marker_drift_mm = 0.0;  // mean |r(end of hold) - r(start of hold)| over markers
  double hold_force_drift_mN = 0.0;   // force residual change over the hold
  // Correlation (Pearson) of each marker's RMS residual with its proximity (minus distance).
  std::map<std::string, double> proximity_correlation;
  std::vector<std::string> findings;  // readable sentences
};

IndentationResidualAnalysis analyse_indentation_residuals(const IndentationMeasurements& measured, const IndentationPrediction& predicted,
                                   const InstrumentNoise& noise, const ResidualContext& context);
nlohmann::json to_json(const IndentationResidualAnalysis& analysis);

}  // namespace prostasim::diagnosis
