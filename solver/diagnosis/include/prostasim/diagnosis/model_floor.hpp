#pragma once
// The forward model's own discretisation error (its "model floor"), estimated without the truth
// and carried in the diagnosis' error model, so the diagnosis does not name effects to explain
// mesh error. The model's segmentation is meshed again, finer and with other seeds than any
// twin's default (truth_model.hpp's fine-mesh machinery, cached by hashes), the null prediction
// is run there and sampled as measured: d = refined - model. The diagnosis then predicts a
// corrected f(theta): a ratio (refined / model) on the rows whose channel scales with the
// stiffness (the guide force: a P1 mesh of near-incompressible tissue is uniformly too stiff, so
// its force sensitivities are too large by the same factor) and an offset d on the others (the
// markers follow the guide's imposed travel); and it widens every row's sigma by what the
// correction does not know: the scatter of the refined predictions between the seeds (per group
// of rows, calibrated by leaving each refined mesh out) plus a fraction of |d| for the refined
// meshes' own error. Or, in the modal form, carries what the correction does not know as a few
// correlated modes (the refined meshes' deviations from their mean, a scale per channel, a
// fraction of d) with a unit prior each, and a small diagonal remainder per channel: the mesh
// draw is one smooth field, so a per-row variance large enough for it hides effects a mesh
// draw cannot make (model_floor_modes.cpp).
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/scenario/scenario_model.hpp"

namespace prostasim::diagnosis {

struct ModelFloorOptions {
  std::string mode = "none";          // "none" | "refined"
  std::string correction = "ratio";   // "ratio": the ratio channels scaled, the others offset; "offset": all offset
  std::string labels;                 // the segmentation; empty: the one recorded in mesh_quality.json
  std::string dir;                    // cache of the refined meshes and predictions; empty: OUT/model_floor
  double tet_ratio = 3.5;             // refined tetrahedra over the model's (>= 3)
  int meshes = 4;                     // refined meshes, of seeds seed, seed + 1, ... (>= 3: calibrated)
  long long seed = -1;                // < 0: the model mesh's seed + 100 (the twin's default is + 1)
  double cell_size_mm = 0.0;          // > 0: every refined mesh at this cell size (TruthOptions::cell_size_mm)
  double unknown_fraction = 0.1;      // sigma added for the refined mesh's own error, as a fraction of |d|
  std::string form = "diagonal";      // "diagonal": a variance per row; "modal": modes + a remainder per channel
  // modal: the remainder per channel from the refined meshes left out one at a time: "largest"
  // (the worst one's) or "mean" (their mean square: the expected miss of one more mesh draw).
  std::string remainder = "largest";
  // modal: a mode along each candidate's sensitivity, sized so the refined meshes left out one at
  // a time score ~1 on one degree of freedom along it (calibrate_floor_along).
  bool along_candidates = false;
  // along_candidates: what the along mode sizes to 1: "mean" (the left-out meshes' mean score
  // along the candidate: a right variance for Gaussian draws) or "largest" (the worst one's: mesh
  // draws are heavy-tailed along the stiffness candidates, so a mean of 16 under-states the next draw).
  std::string along_size = "mean";
  // After the last effect: each fitted parameter's sensitivity on the first gain_meshes refined
  // meshes against the model's, so its magnitude is also given on the refined meshes' scale (a
  // coarse P1 mesh answers a stiffness change by less or more than a finer one; mesh_gain.hpp).
  // 0: not measured.
  int gain_meshes = 0;
};

// Checks the mode, correction and counts; UsageError naming the option.
void validate(const ModelFloorOptions& options);

// How the rows are corrected, from the numbers alone (no simulation): unit-tested.
struct ModelFloorSettings {
  std::vector<std::string> ratio_channels;  // channels corrected by a ratio ("force")
  double unknown_fraction = 0.1;
  // A ratio row needs a model prediction of at least this many of its sigma; below it (before
  // contact) the row is offset.
  double ratio_min_over_sigma = 10.0;
  std::string form = "diagonal";  // "diagonal" | "modal" (three or more refined meshes)
  std::string remainder = "largest";  // modal: "largest" | "mean" over the left-out meshes
  // modal: channels whose refined mean gets a scale mode (displacements and forces, zero at rest;
  // not positions, whose scale would depend on where the anatomy lies in world space).
  std::vector<std::string> scale_channels = {"force", "markers"};
};

struct ModelFloor {
  bool active = false;
  Eigen::VectorXd model_null;    // the diagnosis' model without effects, sampled as measured
  Eigen::VectorXd refined_mean;  // the refined meshes' mean null prediction
  Eigen::VectorXd difference;    // refined_mean - model_null
  Eigen::VectorXd scale, offset;  // corrected prediction = scale .* f + offset
  Eigen::VectorXd sigma;         // what the correction does not know, per row (>= 0); modal: the remainder
  nlohmann::json record = nlohmann::json::object();  // diagnosis.json's model_floor
  // The modal form: the floor's covariance is diag(noise^2 + sigma^2) + modes modes^T. Every
  // column is a mode in the rows' units per prior sd (unit prior); mode_gain (modes x rows) gives
  // the amplitudes a* = argmin |(y - c - modes a) / sd|^2 + |a|^2 = mode_gain (y - c) of the
  // observed y for a corrected prediction c. Empty without modes.
  Eigen::MatrixXd modes;
  std::vector<std::string> mode_names;
  Eigen::MatrixXd mode_gain;
  Eigen::VectorXd observed;
  // modal: the degree-of-freedom share of every row with_mode_rows gives (the data rows, then the
  // modes): a data row's leverage of the modes, a mode row 1 - E[a*^2]; the shares sum to the
  // modes' count, which the modes' prior rows add to the rows without adding data.
  Eigen::VectorXd fitted_share;
  std::vector<Eigen::VectorXd> refined_nulls;  // the refined meshes' null predictions (modal: for calibrate_floor_along)
  ModelFloorSettings settings;                 // how it was made

  bool modal() const { return active && modes.cols() > 0; }
  Eigen::VectorXd correct(const Eigen::VectorXd& prediction) const;
  // The observations with sigma^2 + floor sigma^2 per row.
  Observations widen(const Observations& observations) const;
  // What the diagnosis fits (variable projection): the corrected prediction plus the modes at
  // their amplitudes a*, then a* itself for the rows with_mode_rows appends (value 0, sigma 1),
  // so the chi-square over all rows is r^T C^-1 r with the floor's covariance C exactly
  // (Woodbury). Without modes: correct().
  Eigen::VectorXd predict(const Eigen::VectorXd& prediction) const;
  // One row per mode appended (value 0, sigma 1, channel "model_floor_modes", a group of their
  // own below every other: held out together, never predicted by the insertion's prefix scheme).
  Observations with_mode_rows(const Observations& observations) const;
  // widen() then with_mode_rows(): the observations the diagnosis judges.
  Observations judged(const Observations& observations) const { return with_mode_rows(widen(observations)); }
};

// From the model's and the refined meshes' null predictions (in the rows of `observations`).
// The floor's variance per row is c_channel^2 (s_g^2 + unknown_fraction^2 d_i^2), with s_g^2 the
// scatter of the refined predictions between the meshes (sample variance, times 1 + 1/meshes:
// the data's own mesh is one more draw) averaged over the row's group and channel (0 with one
// refined mesh), and c_channel^2 >= 1 the leave-one-out calibration over the refined meshes
// (three or more): the largest ratio, over the meshes, of a mesh's squared miss from the
// others' mean to the others' floor variance, summed over the channel.
// The modal form (settings.form "modal", three or more meshes): the correction as above; the
// modes are each refined mesh's deviation from their mean times sqrt((1 + 1/meshes) / (meshes -
// 1)) (so modes modes^T is their sample covariance, inflated for the data's own draw), per scale
// channel the refined mean times the scatter of the meshes' scale against it, and unknown_fraction
// d; the remainder per channel, in noise units, by leave-one-out: each refined mesh's miss from
// the others' mean, less the others' modes at their amplitudes (fitted with their prior), must
// have an RMS within it (the largest over the meshes, or with settings.remainder "mean" their mean
// square).
ModelFloor make_model_floor(const Observations& observations, const Eigen::VectorXd& model_null,
                            const std::vector<Eigen::VectorXd>& refined_nulls, const ModelFloorSettings& settings);

// The refined meshes of the model file's segmentation (made or found again in the cache) and
// `null_on`, which runs the experiment's null prediction on another model of the same anatomy,
// sampled as measured. `key` identifies the experiment and its sampling (scenario, markers,
// times): the predictions are cached under it and the refined mesh's hash beside the meshes, so
// later trials of the same case reuse them. Writes into options.dir (or out_dir / "model_floor").
using NullPredictionOn = std::function<Eigen::VectorXd(const scenario::ScenarioModel& model)>;
ModelFloor estimate_model_floor(const ModelFloorOptions& options, const std::string& model_path,
                                const std::filesystem::path& out_dir, const Observations& observations,
                                const Eigen::VectorXd& model_null, const NullPredictionOn& null_on,
                                const nlohmann::json& key, const ModelFloorSettings& settings);

// A direction in the rows (the rows' units): a candidate's corrected sensitivity at the null,
// f(null + step) - f(null) through ModelFloor::correct.
struct FloorDirection {
  std::string name;
  Eigen::VectorXd rows;
};

// The modal floor along the directions a candidate's score test looks: its modes come from a few
// mesh draws, so along a candidate's sensitivity s a new draw can score far more than chi-square(1)
// (nodal phantom, 16 refined meshes: a left-out mesh's (s^T C^-1 e)^2 / s^T C^-1 s averages 2.8-9.0
// over the seven candidates). Each refined mesh left out in turn (the others' modes, the floor's
// remainder) gives that score; where its mean t exceeds 1 a mode alpha s is added, alpha^2 = (t - 1) /
// s^T C^-1 s, so the variance along the score's direction is t times the modes'. Two passes (the
// added modes change C along the others). The modes are named along_NAME; the gain and the record
// are made again. A direction of zero size is skipped. UsageError without modes. With size
// "largest" the largest left-out score takes the mean's place (ModelFloorOptions::along_size).
void calibrate_floor_along(ModelFloor& floor, const Observations& observations,
                           const std::vector<FloorDirection>& directions, const std::string& size = "mean");

// Every row of an active floor (model_floor.csv): the observation, its channel and unit (mm for
// markers and tip, mN for forces; every value column is in the row's unit, scale is a ratio),
// the model's and the refined meshes' null predictions, their difference, the correction and
// the floor's and the noise's sigma. Nothing is written without a floor.
void write_model_floor_csv(const std::filesystem::path& path, const Observations& observations, const ModelFloor& floor);

// After the last effect: the residual the corrected model leaves, per channel and per group, in
// noise sigma and in noise + floor sigma; `unexplained` when its chi-square (noise + floor) is
// above the significance level; a sentence saying so (against the noise alone without a floor).
nlohmann::json unexplained_residual(const Observations& noise_only, const Observations& widened,
                                    const Eigen::VectorXd& corrected_prediction, int fitted_parameters,
                                    double significance, bool with_floor);

}  // namespace prostasim::diagnosis
