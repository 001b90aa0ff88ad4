#pragma once
// The twin's CalculiX truth (prostasim-twin --truth calculix): the indentation's "measured"
// markers and guide force made by CalculiX (ccx) on the project's own mesh, with a law the
// diagnosis' linear model does not have (NLGEOM, *HYPERELASTIC NEO HOOKE with C10 = E/(4(1+nu)),
// D1 = 6(1-2nu)/E per organ), or the linear law (a control: it must reproduce the model).
//
// Two loadings (--truth-loading). "driven" (the default): the load is the project's own linear run: every lumen node
// that touches the guide at some instrument sample of that run (a contact point within the
// tolerance of the guide's surface, its nodes) is driven along its displacement history in that
// run from the first sample at which it touches (free before: driven earlier, a node would pull
// the neo-Hookean tissue along the linear tissue's free path), one ccx step per instrument sample
// (samples where nothing moves cost no step). The
// bones are fixed as in the model. The markers are interpolated in ccx's nodal displacements with
// the model's own embedding (the same world points), the guide force is the sum of the reaction
// forces on the driven nodes along the guide's travel. The driven nodes cannot slide along the
// guide as they do under the model's frictionless contact, so a neo-Hookean truth differs from the
// model's neo-Hookean run by the load as well as by the solver. "contact": the guide is a rigid
// body in ccx (its surface meshed where the linear run touches it: calculix_guide_mesh.hpp) moved
// along the guide's travel, in frictionless node-to-surface penalty contact with the same tissue
// surface points the model's guide contact uses (fem::CalculixContactHistory); the guide force
// is the guide's total reaction along the travel. It differs from the model only by the law, the
// solver and the penalty (max_penetration_mm in truth.json says how far the points end inside the
// exact guide); with the linear law it is the model to 2 mN at 3 mm.
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "prostasim/diagnosis/experiment_case.hpp"

namespace prostasim::diagnosis {

struct CalculixTruthOptions {
  bool neo_hookean = true;   // false: *ELASTIC, no NLGEOM (the control)
  int increments = 2;        // NLGEOM: first (and largest) increment 1 / increments of a step
  double residual_tolerance = 1e-7;  // ccx's *CONTROLS field criteria (its default is 0.005)
  // A contact point of the linear run this close to the guide's surface (or inside) touches it.
  double contact_tolerance_mm = 0.01;
  // How ccx loads the tissue: "driven" (the nodes above) or "contact" (the guide a rigid body in
  // ccx's frictionless node-to-surface contact with the model's guide contact points).
  std::string loading = "driven";
  double contact_penalty_kpa_per_mm = 1e6;  // contact: ccx's K (pressure per overclosure)
  int guide_segments = 64;                  // contact: the guide mesh's angular steps per turn
  double guide_margin_mm = 3.0;             // contact: the guide mesh beyond the linear run's contact
  // Where the deck and ccx's files go (kept). Empty: a folder in the system's temporary
  // directory, removed after a successful run, kept (and named) after a failed one.
  std::filesystem::path work_dir;
  // Where finished ccx runs are kept and found again by their deck and ccx (calculix_run_cache.hpp);
  // empty: ccx runs every time.
  std::filesystem::path cache_dir;
};

// "2.20" from `ccx -v`; InputError naming --truth calculix when ccx is not on the PATH.
std::string calculix_version();

struct CalculixTruthRun {
  IndentationPrediction prediction;  // at the instrument samples (camera and load cell)
  nlohmann::json record;             // what made the data, for truth.json
};

// The case's indentation with the hidden effects made by CalculiX. The structural effects
// (organ_stiffness_bias, interface_sliding, boundary_penalty's springs: SPRING1 elements) change
// the model ccx runs on (and the linear run that drives it), viscoelastic_relaxation the force
// afterwards as in the forward model. InputError naming the setting for hidden
// hyperelastic_material (the law is --truth-law), when ccx does not converge (the step, time and guide depth, the
// log; raise --truth-increments or lower --travel-mm), or when the run touches nothing.
CalculixTruthRun calculix_indentation_truth(const IndentationCase& model_case, const EffectValues& hidden,
                                            const CalculixTruthOptions& options);

}  // namespace prostasim::diagnosis
