#pragma once
// One scenario run end to end: tissue backend for the mode, actors from the scenario settings,
// markers embedded, steps, and (when an output folder is given) markers.csv, force.csv,
// fields.pvd with its VTU series and summary.json (simulation_output.hpp).
#include <filesystem>
#include <functional>
#include <vector>

#include <nlohmann/json.hpp>

#include "prostasim/contact/guide.hpp"
#include "prostasim/contact/marker_embedding.hpp"
#include "prostasim/scenario/needle_actor.hpp"
#include "prostasim/scenario/scenario_config.hpp"
#include "prostasim/scenario/scenario_model.hpp"
#include "prostasim/scenario/scenario_runner.hpp"

namespace prostasim::scenario {

struct SimulationOptions {
  std::filesystem::path out_dir;  // empty: nothing written (tests)
  std::function<void(const StepRecord&)> on_step;  // progress, after each step
  // Extra entries for summary.json (inputs, options).
  nlohmann::json provenance = nlohmann::json::object();
  // Condensed and quasi-static modes: solve the responses of every declared node up front
  // instead of on first use (same results to rounding; for speed comparisons). The environment
  // variable PROSTASIM_EAGER_RESPONSES=1 sets it too, so the stage can be compared as a process.
  bool eager_responses = false;
};

struct SimulationResult {
  std::vector<double> time_s;  // 0, then the end of each step
  std::vector<contact::EmbeddedMarker> markers;
  // [sample][marker] displacement (mm), samples as time_s.
  std::vector<std::vector<Eigen::Vector3d>> marker_displacement_mm;
  std::vector<StepRecord> steps;
  GuidePlacement guide;
  ScenarioRunSummary run;
  TissueTimings tissue_timings;
  Eigen::VectorXd final_displacement_mm;  // full field at the end
  std::vector<NeedleStepValues> needle_trajectory;  // the needle's tip per step (insertion)
  nlohmann::json summary;                 // as written to summary.json
  double total_s = 0.0;
};

// The needle actor's settings of a scenario (material, insertion, rotation schedule from
// settings.needle). With the guide the needle starts in it along its travel direction and rides
// on it (the guide's push moves the base: `trajectory`); without, needle.axis and
// needle.tip_start_mm are required. InputError otherwise, or for a moving guide off the axis.
NeedleActorSettings needle_actor_settings(const ScenarioSettings& settings, const GuidePlacement* guide,
                                          const contact::GuideTrajectory& trajectory);

// InputError on bad input (markers outside the mesh, guide inside tissue, ...).
SimulationResult run_simulation(const ScenarioModel& model, const ScenarioSettings& settings,
                                const std::vector<contact::MarkerDefinition>& markers,
                                const SimulationOptions& options = {});

}  // namespace prostasim::scenario
