#pragma once
// The inputs prostasim-twin and prostasim-diagnose share: model file, scenario (bundled name or
// file, guide axis from the phantom), markers, instrument noise, and the forward model built
// from them with the same settings, so both stages simulate exactly the same thing.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "prostasim/diagnosis/insertion_forward.hpp"
#include "prostasim/diagnosis/twin.hpp"
#include "prostasim/diagnosis/twin_measurements.hpp"

namespace prostasim::diagnosis {

struct TwinCaseOptions {
  std::string model;                 // model.json (prostasim-materials)
  std::string scenario = "indentation";
  std::string scenario_file;         // overrides scenario
  std::string phantom;               // phantom.json: guide axis
  std::string markers;               // markers.csv (marker, x_mm, y_mm, z_mm)
  std::string noise;                 // instruments.json; empty: data/instruments.json
  double hold_s = -1.0;              // < 0: the scenario's hold, or 10 s when it has none
  double travel_mm = -1.0;           // < 0: the scenario's
  double forward_time_step_s = 0.1;  // quasi-static forward step
  // The needle insertion (insertion_forward.hpp): bundled name or file.
  std::string insertion_scenario = "insertion";
  std::string insertion_scenario_file;
  double insertion_time_step_s = 0.0;  // <= 0: the insertion scenario's
};

// Registers the options on a CLI11 app (a template so the library does not depend on CLI11).
template <class App>
void add_twin_case_options(App& app, TwinCaseOptions& o) {
  app.add_option("--model", o.model, "model file (model.json from prostasim-materials)")->required();
  app.add_option("--scenario", o.scenario, "bundled scenario name (data/scenarios/NAME.json)");
  app.add_option("--scenario-file", o.scenario_file, "scenario file (JSON); overrides --scenario");
  app.add_option("--phantom", o.phantom, "phantom.json: take the guide axis from its rectal lumen");
  app.add_option("--markers", o.markers, "markers CSV (marker, x_mm, y_mm, z_mm), e.g. the phantom's");
  app.add_option("--noise", o.noise, "instrument noise (default: data/instruments.json)");
  app.add_option("--hold-s", o.hold_s, "hold after the push in s (default: the scenario's, or 10 s)");
  app.add_option("--travel-mm", o.travel_mm, "guide travel in mm (default: the scenario's)");
  app.add_option("--forward-time-step", o.forward_time_step_s, "quasi-static forward time step in s (> 0)");
  app.add_option("--insertion-scenario", o.insertion_scenario,
                 "bundled needle-insertion scenario name (data/scenarios/NAME.json)");
  app.add_option("--insertion-scenario-file", o.insertion_scenario_file,
                 "needle-insertion scenario file (JSON); overrides --insertion-scenario");
  app.add_option("--insertion-time-step", o.insertion_time_step_s,
                 "insertion forward time step in s (default: the scenario's)");
}

struct TwinCase {
  scenario::ScenarioModel model;
  scenario::ScenarioSettings settings;
  std::vector<contact::MarkerDefinition> markers;
  InstrumentNoise noise;
  std::unique_ptr<IndentationForward> forward;  // refers to `model`
  nlohmann::json provenance;                    // the resolved inputs, for reports
};

// end_time_s > 0 extends the simulated time to cover measurements that last longer.
// markers_override replaces --markers (e.g. positions from measured data).
std::unique_ptr<TwinCase> load_twin_case(const TwinCaseOptions& options, double end_time_s,
                                         std::optional<std::vector<contact::MarkerDefinition>> markers_override = {});

struct InsertionCase {
  scenario::ScenarioModel model;
  scenario::ScenarioSettings settings;
  std::filesystem::path scenario_file;
  std::vector<contact::MarkerDefinition> markers;  // may be empty (tip only)
  InstrumentNoise noise;
  std::unique_ptr<InsertionForward> forward;  // refers to `model`
  nlohmann::json provenance;
};

// The insertion scenario of the options (phantom guide axis applied), the model and the noise.
// markers_override replaces --markers (e.g. the markers the insertion data has; {} for none).
std::unique_ptr<InsertionCase> load_insertion_case(const TwinCaseOptions& options,
                                                   std::optional<std::vector<contact::MarkerDefinition>> markers_override = {});

}  // namespace prostasim::diagnosis
