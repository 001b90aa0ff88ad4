#pragma once
// The options prostasim-twin, prostasim-diagnose and the diagnosis benchmarks share: the model,
// the scenarios (bundled names or files), markers, phantom, noise and the forward models' steps
// (diagnosis/experiment_case.hpp turns them into the simulated experiments).
#include <CLI/CLI.hpp>

#include "prostasim/diagnosis/experiment_case.hpp"
#include "prostasim/diagnosis/model_floor.hpp"
#include "prostasim/diagnosis/truth_model.hpp"
#include "prostasim/pipeline/stage.hpp"

namespace prostasim::stages {

// Registers the options on a stage's command line; bundled names and the default noise are
// looked up in the build's data folder.
inline void add_experiment_case_options(CLI::App& app, diagnosis::ExperimentCaseOptions& o) {
  o.bundled_data_dir = pipeline::data_dir();
  app.add_option("--model", o.model, "model file (model.json from prostasim-materials)")->required();
  app.add_option("--scenario", o.scenario, "bundled scenario name (data/scenarios/NAME.json)");
  app.add_option("--scenario-file", o.scenario_file, "scenario file (JSON); overrides --scenario");
  app.add_option("--phantom", o.phantom, "phantom.json: its rectal axis is compared with the guide pose used");
  app.add_option("--markers", o.markers, "markers CSV (marker, x_mm, y_mm, z_mm), e.g. the phantom's");
  app.add_option("--noise", o.noise, "instrument noise (default: data/instruments.json)");
  app.add_option("--hold-s", o.hold_s, "hold after the push in s (default: the scenario's, or 10 s)");
  app.add_option("--travel-mm", o.travel_mm, "guide travel in mm (default: the scenario's)");
  app.add_option("--forward-time-step", o.forward_time_step_s, "quasi-static forward time step in s (> 0)");
  app.add_option("--neo-hookean-step", o.neo_hookean_time_step_s,
                 "time step in s of the neo-Hookean forward runs (hyperelastic_material; default 0.5, a divisor of the "
                 "simulated time)");
  app.add_option("--insertion-scenario", o.insertion_scenario,
                 "bundled needle-insertion scenario name (data/scenarios/NAME.json)");
  app.add_option("--insertion-scenario-file", o.insertion_scenario_file,
                 "needle-insertion scenario file (JSON); overrides --insertion-scenario");
  app.add_option("--insertion-time-step", o.insertion_time_step_s,
                 "insertion forward time step in s (default: the scenario's)");
}

// prostasim-twin's choice of what makes the "measured" data (diagnosis/truth_model.hpp).
inline void add_truth_options(CLI::App& app, diagnosis::TruthOptions& o) {
  app.add_option("--truth", o.kind,
                 "what makes the data: same (the diagnosis' own model, the default), fine-mesh (the segmentation "
                 "meshed again at >= 3x the tetrahedra with another seed) or calculix (CalculiX on the model's mesh, "
                 "loaded as --truth-loading says; the indentation only)");
  app.add_option("--truth-labels", o.labels,
                 "fine-mesh: the segmentation (default: the label map recorded in the model mesh's mesh_quality.json)");
  app.add_option("--truth-mesh-dir", o.mesh_dir,
                 "fine-mesh: folder keeping the truth's mesh and model for later trials (default: OUT/truth_mesh)");
  app.add_option("--truth-tet-ratio", o.tet_ratio, "fine-mesh: target tetrahedra over the model mesh's (>= 3)");
  app.add_option("--truth-mesh-seed", o.seed, "fine-mesh: mesher seed (default: the model mesh's + 1)");
  app.add_option("--truth-cell-size-mm", o.cell_size_mm,
                 "fine-mesh: mesh at this cell size for every seed instead of searching one for the target count "
                 "(default 0: search)");
  app.add_option("--truth-law", o.law, "calculix: neo_hookean (NLGEOM, NEO HOOKE per organ; the default) or linear");
  app.add_option("--truth-increments", o.calculix_increments,
                 "calculix: first increment of each ccx step as 1 / N of it (NLGEOM; default 2)");
  app.add_option("--truth-loading", o.calculix_loading,
                 "calculix: driven (the guide's contact nodes along the model's linear run; the default) or contact "
                 "(the guide a rigid body in ccx's frictionless contact with the model's guide contact points)");
  app.add_option("--truth-contact-penalty", o.calculix_contact_penalty_kpa_per_mm,
                 "calculix contact: ccx's penalty K in kPa/mm (default 1e6)");
  app.add_option("--truth-guide-segments", o.calculix_guide_segments,
                 "calculix contact: the guide mesh's angular steps per turn (default 64)");
  app.add_option("--truth-ccx-dir", o.calculix_dir, "calculix: keep ccx's deck and files in this folder");
  app.add_option("--truth-ccx-cache", o.calculix_cache,
                 "calculix: reuse a finished ccx run of the same deck and ccx from this folder, keep new runs there");
}

// prostasim-diagnose's model floor (diagnosis/model_floor.hpp).
inline void add_model_floor_options(CLI::App& app, diagnosis::ModelFloorOptions& o) {
  o.mode = "none";
  app.add_option("--model-floor", o.mode,
                 "none (the default: data the model made itself, e.g. the bundled demo) or refined (data the model did "
                 "not make: the model's segmentation meshed finer with other seeds, the difference carried in the "
                 "error model)");
  app.add_option("--model-floor-correction", o.correction,
                 "refined: ratio (the guide force scaled by refined / model, the markers offset; the default) or offset");
  app.add_option("--model-floor-dir", o.dir,
                 "refined: folder keeping the refined meshes and predictions for later runs (default: OUT/model_floor)");
  app.add_option("--model-floor-meshes", o.meshes, "refined: refined meshes of different seeds (1..32, default 4; >= 3 calibrates the floor's sigma)");
  app.add_option("--model-floor-tet-ratio", o.tet_ratio, "refined: tetrahedra over the model mesh's (>= 3, default 3.5)");
  app.add_option("--model-floor-seed", o.seed, "refined: first mesher seed (default: the model mesh's + 100)");
  app.add_option("--model-floor-cell-size-mm", o.cell_size_mm,
                 "refined: mesh every refined mesh at this cell size instead of searching one per seed for the target "
                 "count (default 0: search; give the truth's --truth-cell-size-mm)");
  app.add_option("--model-floor-labels", o.labels,
                 "refined: the segmentation (default: the label map recorded in the model mesh's mesh_quality.json)");
  app.add_option("--model-floor-form", o.form,
                 "refined: diagonal (a variance per row; the default) or modal (the refined meshes' deviations, a "
                 "scale per channel and the difference as correlated modes, plus a small remainder per row)");
  app.add_option("--model-floor-remainder", o.remainder,
                 "refined, modal: the remainder per channel from the refined meshes left out one at a time: largest (the "
                 "worst one's; the default) or mean (their mean square)");
  app.add_flag("--model-floor-along-candidates", o.along_candidates,
               "refined, modal: a mode along each candidate's sensitivity, sized so the refined meshes left out one at "
               "a time score ~1 along it (for --screen-past-noise; off by default)");
  app.add_option("--model-floor-along-size", o.along_size,
                 "refined, modal, along candidates: the left-out meshes' mean score along each candidate sized to 1 "
                 "(mean, the default) or the largest one's (largest: for heavy-tailed mesh draws)");
  app.add_option("--model-floor-gain-meshes", o.gain_meshes,
                 "refined: after the last effect, each fitted parameter's sensitivity on this many of the refined "
                 "meshes against the model's, and its magnitude on their scale (one refined run per parameter and "
                 "mesh, kept with the floor's; default 0: not measured)");
  app.add_option("--model-floor-unknown-fraction", o.unknown_fraction,
                 "refined: sigma added for the refined mesh's own error, as a fraction of the difference (default 0.1)");
}

}  // namespace prostasim::stages
