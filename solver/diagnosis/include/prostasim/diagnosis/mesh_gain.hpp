#pragma once
// A fitted parameter's magnitude on the refined meshes' scale. The floor corrects the model's
// prediction at the null and carries the mesh draw's scatter, but a coarse P1 mesh also answers a
// parameter change by more or less than a finer mesh does, so the value that fits the data on the
// model's mesh is not the value a finer mesh (or the tissue) needs. Seen on the nodal phantom
// against a fine-mesh truth: every prostate stiffness factor fitted 10-13 % too far from 1 in log
// (0.616 -> 0.586, 1.6 -> 1.673, 1.86 -> 2.011), two to four times the fits' own uncertainty
// (docs/benchmarks/diagnosis.md, "Magnitudes on the refined meshes' scale").
//
// The gain is measured on the floor's refined meshes, without the data: g = s^T C^-1 r / s^T C^-1 s,
// with s the model's corrected sensitivity (one finite-difference step at the null, as the floor's
// along-candidate modes take it), r a refined mesh's (its prediction at the same step minus its
// null) and C the covariance the fit weighs the rows with: noise^2 + floor sigma^2 per row and,
// in the modal form, the floor's modes. (In the diagonal metric alone the force, which the floor's
// ratio already corrects, outweighs the markers: the truth mesh's gain along the prostate reads
// 0.91 there, 1.12 with the modes, which take up the force's scale, as its fits show.) A positive
// parameter (lower bound above 0: the stiffness factors, the relaxation time, the interface factor)
// maps in log about its null, value = null (fitted / null)^(1/g); the others linearly, value =
// null + (fitted - null) / g.

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/diagnosis/model_floor.hpp"
#include "prostasim/scenario/scenario_model.hpp"

namespace prostasim::diagnosis {

struct MeshGain {
  std::string effect, parameter;
  double fitted_value = 0.0;   // on the model's mesh (the corrected model's value)
  std::vector<double> gains;   // one per refined mesh; none when s has no size (no refined run)
  double gain = 1.0;           // their mean (NaN without gains: the value stays as fitted)
  double gain_sd = 0.0;        // their sample standard deviation (0 with one mesh)
  double refined_value = 0.0;  // the fitted value on the refined meshes' scale (at the mean gain)
  // The refined value at gain +- gain_sd: how far the meshes' disagreement moves it.
  double refined_value_low = 0.0, refined_value_high = 0.0;
};

// g = s^T C^-1 r / s^T C^-1 s, C = diag(sigma^2) + modes modes^T (no modes: the diagonal alone):
// how the fit's weighted projection of the data on s answers a refined mesh's r. InternalError
// when the rows differ; NaN when s has no size in the metric.
double sensitivity_gain(const Eigen::VectorXd& model_sensitivity, const Eigen::VectorXd& refined_sensitivity,
                        const Eigen::VectorXd& sigma, const Eigen::MatrixXd& modes = Eigen::MatrixXd());

// The fitted value on the refined meshes' scale for gain g (> 0): in log about the null for a
// positive parameter, linearly otherwise. A gain <= 0 or NaN leaves the value as fitted.
double value_on_refined_scale(const EffectParameter& parameter, double fitted_value, double gain);

// The prediction, sampled as measured, of `model` (the diagnosis' own when null) with `effects`.
using PredictionWithEffects = std::function<Eigen::VectorXd(const scenario::ScenarioModel* model, const EffectValues& effects)>;

// For every parameter of every fitted effect: its gain on the first options.gain_meshes refined
// meshes of `floor` (made by estimate_model_floor with the same options, model, out_dir and key).
// One model run per parameter; one refined run per parameter and mesh, cached beside the mesh's
// null prediction (so later trials of the case reuse it). Empty when options.gain_meshes is 0.
std::vector<MeshGain> estimate_mesh_gains(const ModelFloorOptions& options, const std::string& model_path,
                                          const std::filesystem::path& out_dir, const ModelFloor& floor,
                                          const Observations& observations, const std::vector<EffectSpec>& candidates,
                                          const EffectValues& fitted, const PredictionWithEffects& predict,
                                          const nlohmann::json& key);

// diagnosis.json's model_floor.mesh_gains and the lines of diagnosis.txt.
nlohmann::json to_json(const std::vector<MeshGain>& gains);
std::string mesh_gain_story(const nlohmann::json& gains);

}  // namespace prostasim::diagnosis
