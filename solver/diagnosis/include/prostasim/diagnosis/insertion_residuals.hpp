#pragma once
// Residual analysis of the insertion (beside indentation_residuals.hpp for the indentation):
// where the measured tip leaves the simulated one (along the needle, toward the bevel side,
// transversal), how the gap grows with depth (an offset, an angle, a curvature), the markers'
// drag along the needle, and the chi-square against the ultrasound noise.
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/diagnosis/insertion_measurements.hpp"
#include "prostasim/diagnosis/instrument_noise.hpp"

namespace prostasim::diagnosis {

struct InsertionResidualAnalysis {
  InsertionErrors errors;
  double chi_square = 0.0;
  int degrees_of_freedom = 0;
  double p_value = 1.0;
  // Tip residual (measured - predicted) components, RMS over samples (mm).
  double along_needle_rms_mm = 0.0;
  double toward_bevel_rms_mm = 0.0;
  double transversal_rms_mm = 0.0;
  // Toward-bevel residual fitted as c1 d + c2 d^2 (d depth, mm): its linear and quadratic parts
  // at the deepest sample (mm). A curvature change grows like d^2, a start-angle error like d.
  double bevel_linear_part_mm = 0.0;
  double bevel_quadratic_part_mm = 0.0;
  // Markers (when measured): mean residual along the needle axis (friction drags tissue along).
  double marker_along_needle_mean_mm = 0.0;
  std::vector<std::string> findings;
};

// axis: the insertion direction, bevel_side: the bevel's side at needle angle 0 (unit vectors).
InsertionResidualAnalysis analyse_insertion_residuals(const InsertionMeasurements& measured,
                                                      const InsertionPrediction& predicted,
                                                      const InstrumentNoise& noise, const Eigen::Vector3d& axis,
                                                      const Eigen::Vector3d& bevel_side);
nlohmann::json to_json(const InsertionResidualAnalysis& analysis);

}  // namespace prostasim::diagnosis
