#pragma once
// What the planner may change and what it must respect: the "planning" section of an insertion
// scenario file (every key optional; unknown keys are input errors, like the rest of the file).
//
//   "planning": {
//     "offset_along_mm":   [-25, 4],   entry offset on the guide along its axis (+ toward its tip)
//     "offset_lateral_mm": [-5, 5],    entry offset across the guide (needle axis x guide axis)
//     "tilt_along_deg":    [-30, 30],  insertion direction tilted toward the guide axis
//     "tilt_lateral_deg":  [-30, 30],  ... and sideways
//     "depth_mm":          [1, 75],    insertion depth (cut length beyond the entry)
//     "bevel_deg": 0,                  bevel orientation (needle angle from the start)
//     "bevel_range_deg":   [-180, 180],
//     "turn_at_depth_mm": null,        one 180 deg turn of the bevel at this depth (null: none)
//     "steer_bevel": false,            let the planner change bevel_deg too
//     "avoid": [{"organ": "urethra", "margin_mm": 2}, {"organ": "bladder", "margin_mm": 2}],
//     "tolerance_mm": 0.1,             stop when the tip is this close to the deformed target
//     "accept_mm": 0.5,                a plan farther than this is reported unreachable
//     "max_iterations": 8
//   }
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "prostasim/scenario/scenario_config.hpp"

namespace prostasim::planning {

struct Range {
  double lo = 0.0;
  double hi = 0.0;
  bool contains(double x) const { return x >= lo && x <= hi; }
  double clamp(double x) const { return x < lo ? lo : (x > hi ? hi : x); }
};

struct AvoidedOrgan {
  std::string organ;
  double margin_mm = 2.0;
};

struct PlanningSettings {
  Range offset_along_mm{-25.0, 4.0};
  Range offset_lateral_mm{-5.0, 5.0};
  Range tilt_along_deg{-30.0, 30.0};
  Range tilt_lateral_deg{-30.0, 30.0};
  Range depth_mm{1.0, 75.0};
  double bevel_deg = 0.0;
  Range bevel_range_deg{-180.0, 180.0};
  std::optional<double> turn_at_depth_mm;
  bool steer_bevel = false;
  std::vector<AvoidedOrgan> avoid{{"urethra", 2.0}, {"bladder", 2.0}};
  double tolerance_mm = 0.1;
  double accept_mm = 0.5;
  int max_iterations = 8;
};

// The scenario (needle section required) and its planning section.
struct PlanningScenario {
  scenario::ScenarioSettings scenario;
  PlanningSettings planning;
  std::string source;
};

// Reads a scenario file with an optional "planning" section. InputError naming the file and the
// key on a bad or unknown key, an empty range, or a scenario without a needle.
PlanningScenario read_planning_scenario(const std::filesystem::path& path);
PlanningScenario planning_scenario_from_json(nlohmann::json document, const std::string& source,
                                             const std::filesystem::path& source_dir = {});
PlanningSettings planning_settings_from_json(const nlohmann::json& section, const std::string& source);
nlohmann::json to_json(const PlanningSettings& settings);

}  // namespace prostasim::planning
