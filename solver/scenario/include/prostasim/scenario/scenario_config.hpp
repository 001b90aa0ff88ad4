#pragma once
// Scenario files (data/scenarios/*.json): time stepping, solver mode, Gauss-Seidel settings,
// outputs and the actors. Every key is optional (defaults: the study's indentation on the
// phantom); an unknown key is an InputError naming it, so a typo never silently falls back.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/contact/gauss_seidel.hpp"
#include "prostasim/fem/elastic_body.hpp"
#include "prostasim/scenario/constraint_rounds.hpp"
#include "prostasim/scenario/guide_actor.hpp"
#include "prostasim/scenario/scenario_model.hpp"

namespace prostasim::scenario {

enum class SimulationMode { dynamic, quasi_static, condensed };
const char* to_string(SimulationMode mode);
SimulationMode simulation_mode_from_string(const std::string& text);  // throws UsageError

// The needle (needle_actor.hpp), off unless the scenario file has a "needle" section.
// Start pose: through the guide toward the tissue, along `axis` (default: the guide's travel
// direction, toward the prostate); the tip starts `inside_guide_mm` inside the guide's surface at
// `along_guide_mm` behind the guide's tip centre (the guide placed against the rectal wall), so
// it meets the wall at once. With the guide off, `tip_start_mm` and `axis` are required.
struct NeedleScenarioSettings {
  bool enabled = false;
  double diameter_mm = 1.0;
  double young_modulus_kpa = 7.5e7;  // Nitinol, 75 GPa
  double poisson_ratio = 0.33;
  double length_mm = 80.0;
  double element_length_mm = 2.0;
  double bevel_angle_deg = 45.0;
  double kappa_bevel_per_mm = 0.0;
  double shaft_friction_mN_per_mm = 0.0;  // force per inserted length (docs/needle_friction.md)
  double speed_mm_s = 1.0;
  double start_time_s = 0.0;
  double depth_mm = 60.0;
  double point_spacing_mm = 0.5;
  double sliding_spacing_mm = 6.0;
  double tube_radius_mm = 4.0;
  std::optional<Eigen::Vector3d> axis;
  // With a fixed guide and no axis: aim from the guide's tip at the pose's target (the prostate
  // centroid) instead of along the guide's travel (across the lumen axis, toward the centroid).
  bool aim_at_target = false;
  std::optional<Eigen::Vector3d> tip_start_mm;
  Eigen::Vector3d bevel_side{1.0, 0.0, 0.0};
  double along_guide_mm = 0.0;
  double inside_guide_mm = 0.5;
  std::string rotation_key = "depth_mm";  // or "time_s"
  std::vector<std::pair<double, double>> rotation;  // (key, angle_deg)
};

struct ScenarioSettings {
  std::string name = "indentation";
  std::filesystem::path source_dir;  // folder of the scenario file (for relative paths)
  double time_step_s = 0.01;
  // <= 0: until the guide trajectory ends, plus hold_s.
  double duration_s = 0.0;
  double hold_s = 0.0;
  SimulationMode mode = SimulationMode::dynamic;
  std::optional<fem::ElementFormulation> formulation;  // overrides the model's
  // Override the model's damping and mass when set.
  std::optional<double> rayleigh_alpha_per_s;
  std::optional<double> rayleigh_beta_s;
  std::optional<fem::MassKind> mass;
  contact::GaussSeidelOptions gauss_seidel{1000, 1e-6, 1.0};
  ConstraintRoundOptions constraint_rounds;  // nonlinear tissue's further rounds (constraint_rounds.hpp)
  int vtu_every = 100;  // 0 = no field output
  double marker_projection_tolerance_mm = 1.0;
  GuideSettings guide;
  NeedleScenarioSettings needle;

  // Steps to reach the end (duration_s, else the trajectory end plus the hold), rounded up.
  int step_count(double trajectory_end_s) const;
};

// Reads a scenario file; InputError naming file and key on a bad or unknown key.
ScenarioSettings read_scenario_settings(const std::filesystem::path& path);
ScenarioSettings scenario_settings_from_json(const nlohmann::json& j, const std::string& source);
nlohmann::json to_json(const ScenarioSettings& settings);

// Records prostasim-phantom's rectal axis (phantom.json geometry.rectal_axis_point_mm,
// rectal_axis_direction) as the guide's reference axis: the pose used is compared with it in the
// report (guide.pose.reference_axis), never replaced by it.
void apply_phantom_geometry(ScenarioSettings& settings, const std::filesystem::path& phantom_json);

// Command-line overrides of the guide pose (empty = keep): a pose name, an axis point, axis and
// travel direction (three numbers each; any of them sets pose "scenario"), a markups file (pose
// "markups", path made absolute). UsageError on a conflicting pose name or a zero direction.
void apply_guide_pose_options(GuideSettings& guide, const std::string& pose, const std::vector<double>& axis_point_mm,
                              const std::vector<double>& axis_direction,
                              const std::vector<double>& travel_direction, const std::string& markups_file);

contact::GuideTrajectory make_guide_trajectory(const ScenarioSettings& settings);

}  // namespace prostasim::scenario
