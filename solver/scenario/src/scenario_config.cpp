#include "prostasim/scenario/scenario_config.hpp"

#include <cmath>
#include <set>

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace fs = std::filesystem;

namespace prostasim::scenario {

const char* to_string(SimulationMode mode) {
  switch (mode) {
    case SimulationMode::dynamic: return "dynamic";
    case SimulationMode::quasi_static: return "quasi-static";
    case SimulationMode::condensed: return "condensed";
  }
  return "?";
}

SimulationMode simulation_mode_from_string(const std::string& text) {
  if (text == "dynamic") return SimulationMode::dynamic;
  if (text == "quasi-static" || text == "quasi_static") return SimulationMode::quasi_static;
  if (text == "condensed") return SimulationMode::condensed;
  throw pipeline::UsageError(fmt::format("unknown mode \"{}\" (dynamic, quasi-static, condensed)", text));
}

int ScenarioSettings::step_count(double trajectory_end_s) const {
  const double duration = duration_s > 0.0 ? duration_s : trajectory_end_s + hold_s;
  // Up to the end, not to the nearest step: a 60.67 s insertion in 0.5 s steps takes 122 steps
  // (the last one clamped by the actors), not 121 that stop 0.17 mm short of the depth asked.
  return std::max(0, static_cast<int>(std::ceil(duration / time_step_s - 1e-9)));
}

namespace {

class Reader {
 public:
  Reader(const nlohmann::json& j, std::string where) : j_(j), where_(std::move(where)) {
    PROSTASIM_CHECK(j.is_object(), pipeline::InputError, fmt::format("{}: expected an object", where_));
  }
  ~Reader() noexcept(false) {
    if (std::uncaught_exceptions()) return;
    for (const auto& [key, value] : j_.items())
      if (!used_.count(key) && key.rfind("_comment", 0) != 0)
        throw pipeline::InputError(fmt::format("{}: unknown key \"{}\"", where_, key));
  }
  bool has(const std::string& key) {
    used_.insert(key);
    return j_.contains(key) && !j_.at(key).is_null();
  }
  template <typename T>
  void get(const std::string& key, T& out) {
    if (!has(key)) return;
    try {
      out = j_.at(key).get<T>();
    } catch (const nlohmann::json::exception&) {
      throw pipeline::InputError(fmt::format("{}: key \"{}\" has the wrong type", where_, key));
    }
  }
  void number(const std::string& key, double& out, double lo, double hi) {
    get(key, out);
    PROSTASIM_CHECK(std::isfinite(out) && out >= lo && out <= hi, pipeline::InputError,
                    fmt::format("{}: {} = {} is outside [{}, {}]", where_, key, out, lo, hi));
  }
  void vector(const std::string& key, Eigen::Vector3d& out) {
    if (!has(key)) return;
    const auto& v = j_.at(key);
    PROSTASIM_CHECK(v.is_array() && v.size() == 3 && v[0].is_number() && v[1].is_number() && v[2].is_number(),
                    pipeline::InputError, fmt::format("{}: {} must be three numbers", where_, key));
    out = {v[0].get<double>(), v[1].get<double>(), v[2].get<double>()};
  }
  const nlohmann::json& at(const std::string& key) { return j_.at(key); }
  std::string where(const std::string& key) const { return where_ + "." + key; }

 private:
  const nlohmann::json& j_;
  std::string where_;
  std::set<std::string> used_;
};

}  // namespace

namespace {

// The time stepping, the solver and the outputs (everything but the two instruments).
void read_run_settings(Reader& r, const std::string& source, ScenarioSettings& s) {
  std::string text;
  if (r.has("mode")) {
    r.get("mode", text);
    try {
      s.mode = simulation_mode_from_string(text);
    } catch (const pipeline::UsageError& e) {
      throw pipeline::InputError(source + ": " + e.what());
    }
  }
  if (r.has("formulation")) {
    r.get("formulation", text);
    s.formulation = fem::element_formulation_from_string(text);
  }
  if (r.has("rayleigh_alpha_per_s")) {
    double v = 0.0;
    r.number("rayleigh_alpha_per_s", v, 0.0, 1e6);
    s.rayleigh_alpha_per_s = v;
  }
  if (r.has("rayleigh_beta_s")) {
    double v = 0.0;
    r.number("rayleigh_beta_s", v, 0.0, 1e3);
    s.rayleigh_beta_s = v;
  }
  if (r.has("mass")) {
    r.get("mass", text);
    s.mass = fem::mass_kind_from_string(text);
  }
  if (r.has("gauss_seidel")) {
    Reader g(r.at("gauss_seidel"), r.where("gauss_seidel"));
    g.get("max_iterations", s.gauss_seidel.max_iterations);
    PROSTASIM_CHECK(s.gauss_seidel.max_iterations > 0, pipeline::InputError,
                    source + ": gauss_seidel.max_iterations must be positive");
    g.number("tolerance_mm", s.gauss_seidel.tolerance, 1e-15, 1.0);
    g.number("relaxation", s.gauss_seidel.relaxation, 0.01, 1.99);
  }
  if (r.has("constraint_rounds")) {
    Reader c(r.at("constraint_rounds"), r.where("constraint_rounds"));
    c.get("max_rounds", s.constraint_rounds.max_rounds);
    PROSTASIM_CHECK(s.constraint_rounds.max_rounds >= 1 && s.constraint_rounds.max_rounds <= 20, pipeline::InputError,
                    source + ": constraint_rounds.max_rounds must lie in 1..20");
    c.number("tolerance_mm", s.constraint_rounds.tolerance_mm, 0.0, 1.0);
    if (c.has("acceleration")) {
      c.get("acceleration", text);
      PROSTASIM_CHECK(round_acceleration_from_string(text, s.constraint_rounds.acceleration), pipeline::InputError,
                      fmt::format("{}: constraint_rounds.acceleration \"{}\": give aitken or none", source, text));
    }
  }
  if (r.has("output")) {
    Reader o(r.at("output"), r.where("output"));
    o.get("vtu_every", s.vtu_every);
    PROSTASIM_CHECK(s.vtu_every >= 0, pipeline::InputError, source + ": output.vtu_every must be >= 0");
  }
  if (r.has("markers")) {
    Reader m(r.at("markers"), r.where("markers"));
    m.number("projection_tolerance_mm", s.marker_projection_tolerance_mm, 0.0, 100.0);
  }
}

// "guide": its shape, its pose (or where it comes from), its trajectory and its contact.
void read_guide_settings(Reader& r, const std::string& source, GuideSettings& g) {
  std::string text;
  Reader q(r.at("guide"), r.where("guide"));
  q.get("enabled", g.enabled);
  q.number("radius_mm", g.radius_mm, 1e-3, 1e3);
  q.number("length_mm", g.length_mm, 1e-3, 1e4);
  // The pose: "pose" when given; else a markups file, or axis keys, say where it is; else the
  // anatomy (the bundled scenarios give none).
  const bool gives_axis = q.has("axis_point_mm") || q.has("axis_direction") || q.has("travel_direction");
  q.get("markups_file", g.markups_file);
  if (q.has("pose")) {
    q.get("pose", text);
    g.pose = guide_pose_source_from_string(text, source + ": guide.pose");
  } else {
    g.pose = !g.markups_file.empty() ? GuidePoseSource::markups
             : gives_axis            ? GuidePoseSource::scenario
                                     : GuidePoseSource::anatomy;
  }
  PROSTASIM_CHECK(g.markups_file.empty() || g.pose == GuidePoseSource::markups, pipeline::InputError,
                  fmt::format("{}: guide.markups_file is given but guide.pose is \"{}\" (use \"markups\" or "
                              "drop the file)", source, to_string(g.pose)));
  q.vector("axis_point_mm", g.axis_point_mm);
  q.vector("axis_direction", g.axis_direction);
  q.number("tip_along_axis_mm", g.tip_along_axis_mm, -1e4, 1e4);
  q.get("placement", g.placement);
  PROSTASIM_CHECK(g.placement == "touch" || g.placement == "as_given", pipeline::InputError,
                  fmt::format("{}: guide.placement must be \"touch\" or \"as_given\"", source));
  q.number("initial_gap_mm", g.initial_gap_mm, 0.0, 100.0);
  q.vector("travel_direction", g.travel_direction);
  q.number("max_placement_shift_mm", g.max_placement_shift_mm, 0.0, 1e3);
  if (q.has("trajectory")) {
    Reader t(q.at("trajectory"), q.where("trajectory"));
    t.number("distance_mm", g.distance_mm, -1e3, 1e3);
    t.number("speed_mm_s", g.speed_mm_s, 1e-9, 1e4);
    t.number("start_time_s", g.start_time_s, 0.0, 1e5);
    t.get("file", g.trajectory_file);
  }
  if (q.has("contact")) {
    Reader c(q.at("contact"), q.where("contact"));
    c.get("node_set", g.contact_node_set);
    c.get("surface_subdivision", g.surface_subdivision);
    PROSTASIM_CHECK(g.surface_subdivision >= 1 && g.surface_subdivision <= 16, pipeline::InputError,
                    source + ": guide.contact.surface_subdivision must be in [1, 16]");
    if (c.has("surface_shape")) {
      std::string shape;
      c.get("surface_shape", shape);
      g.surface_shape = contact::surface_shape_from_name(shape, source + ": guide.contact.surface_shape");
    }
    c.number("friction_coefficient", g.contact.friction_coefficient, 0.0, 10.0);
    c.number("activation_margin_mm", g.contact.activation_margin_mm, 0.0, 100.0);
    c.number("reach_margin_mm", g.contact.reach_margin_mm, 0.0, 100.0);
    c.number("start_penetration_tolerance_mm", g.contact.start_penetration_tolerance_mm, 0.0, 100.0);
  }
}

// "needle": the instrument, its start and aim, its bevel rotation schedule.
void read_needle_settings(Reader& r, const std::string& source, NeedleScenarioSettings& n) {
  n.enabled = true;
  Reader q(r.at("needle"), r.where("needle"));
  q.get("enabled", n.enabled);
  q.number("diameter_mm", n.diameter_mm, -1e3, 1e3);  // the needle validates (> 0), naming it
  q.number("young_modulus_kpa", n.young_modulus_kpa, -1e12, 1e12);
  q.number("poisson_ratio", n.poisson_ratio, -1.0, 0.5);
  q.number("length_mm", n.length_mm, -1e4, 1e4);
  q.number("element_length_mm", n.element_length_mm, -1e4, 1e4);
  q.number("bevel_angle_deg", n.bevel_angle_deg, -360.0, 360.0);
  q.number("kappa_bevel_per_mm", n.kappa_bevel_per_mm, 0.0, 1.0);
  q.number("shaft_friction_mN_per_mm", n.shaft_friction_mN_per_mm, 0.0, 1e6);
  q.number("speed_mm_s", n.speed_mm_s, 1e-9, 1e4);
  q.number("start_time_s", n.start_time_s, 0.0, 1e5);
  q.number("depth_mm", n.depth_mm, 1e-9, 1e4);
  q.number("point_spacing_mm", n.point_spacing_mm, 1e-6, 100.0);
  q.number("sliding_spacing_mm", n.sliding_spacing_mm, 0.0, 1e3);
  q.number("tube_radius_mm", n.tube_radius_mm, 0.0, 1e3);
  if (q.has("axis")) {
    Eigen::Vector3d v;
    q.vector("axis", v);
    n.axis = v;
  }
  q.get("aim_at_target", n.aim_at_target);
  if (q.has("tip_start_mm")) {
    Eigen::Vector3d v;
    q.vector("tip_start_mm", v);
    n.tip_start_mm = v;
  }
  q.vector("bevel_side", n.bevel_side);
  q.number("along_guide_mm", n.along_guide_mm, -1e3, 1e3);
  q.number("inside_guide_mm", n.inside_guide_mm, 0.0, 1e3);
  if (q.has("rotation")) {
    Reader t(q.at("rotation"), q.where("rotation"));
    t.get("key", n.rotation_key);
    PROSTASIM_CHECK(n.rotation_key == "depth_mm" || n.rotation_key == "time_s", pipeline::InputError,
                    fmt::format("{}: needle.rotation.key must be \"depth_mm\" or \"time_s\"", source));
    if (t.has("keyframes")) {
      const auto& k = t.at("keyframes");
      PROSTASIM_CHECK(k.is_array(), pipeline::InputError, source + ": needle.rotation.keyframes must be [[key, angle_deg], ...]");
      for (const auto& e : k) {
        PROSTASIM_CHECK(e.is_array() && e.size() == 2 && e[0].is_number() && e[1].is_number(), pipeline::InputError,
                        source + ": needle.rotation.keyframes must be [[key, angle_deg], ...]");
        n.rotation.emplace_back(e[0].get<double>(), e[1].get<double>());
      }
    }
  }
}

}  // namespace

ScenarioSettings scenario_settings_from_json(const nlohmann::json& j, const std::string& source) {
  ScenarioSettings s;
  Reader r(j, source);
  r.get("scenario", s.name);
  r.number("time_step_s", s.time_step_s, 1e-6, 10.0);
  r.number("duration_s", s.duration_s, 0.0, 1e5);
  r.number("hold_s", s.hold_s, 0.0, 1e5);
  read_run_settings(r, source, s);
  if (r.has("guide"))
    read_guide_settings(r, source, s.guide);
  else
    s.guide.pose = GuidePoseSource::anatomy;
  if (r.has("needle")) read_needle_settings(r, source, s.needle);
  return s;
}

ScenarioSettings read_scenario_settings(const fs::path& path) {
  ScenarioSettings s = scenario_settings_from_json(pipeline::read_json_file(path), path.string());
  s.source_dir = path.parent_path();
  // A markups file relative to the scenario file's folder (as a trajectory file).
  fs::path markups(s.guide.markups_file);
  if (!markups.empty() && markups.is_relative() && !fs::exists(markups) && !s.source_dir.empty())
    s.guide.markups_file = (s.source_dir / markups).string();
  return s;
}

nlohmann::json to_json(const ScenarioSettings& s) {
  auto vec = [](const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); };
  const GuideSettings& g = s.guide;
  nlohmann::json trajectory = {{"distance_mm", g.distance_mm}, {"speed_mm_s", g.speed_mm_s},
                               {"start_time_s", g.start_time_s}};
  if (!g.trajectory_file.empty()) trajectory["file"] = g.trajectory_file;
  nlohmann::json out = {{"scenario", s.name},
          {"time_step_s", s.time_step_s},
          {"duration_s", s.duration_s},
          {"hold_s", s.hold_s},
          {"mode", to_string(s.mode)},
          {"formulation", s.formulation ? nlohmann::json(to_string(*s.formulation)) : nlohmann::json()},
          {"rayleigh_alpha_per_s", s.rayleigh_alpha_per_s ? nlohmann::json(*s.rayleigh_alpha_per_s) : nlohmann::json()},
          {"rayleigh_beta_s", s.rayleigh_beta_s ? nlohmann::json(*s.rayleigh_beta_s) : nlohmann::json()},
          {"mass", s.mass ? nlohmann::json(to_string(*s.mass)) : nlohmann::json()},
          {"gauss_seidel", {{"max_iterations", s.gauss_seidel.max_iterations},
                            {"tolerance_mm", s.gauss_seidel.tolerance},
                            {"relaxation", s.gauss_seidel.relaxation}}},
          {"constraint_rounds", {{"max_rounds", s.constraint_rounds.max_rounds},
                                 {"tolerance_mm", s.constraint_rounds.tolerance_mm},
                                 {"acceleration", to_string(s.constraint_rounds.acceleration)}}},
          {"output", {{"vtu_every", s.vtu_every}}},
          {"markers", {{"projection_tolerance_mm", s.marker_projection_tolerance_mm}}},
          {"guide",
           {{"enabled", g.enabled},
            {"pose", to_string(g.pose)},
            {"markups_file", g.markups_file.empty() ? nlohmann::json() : nlohmann::json(g.markups_file)},
            {"radius_mm", g.radius_mm},
            {"length_mm", g.length_mm},
            {"axis_point_mm", vec(g.axis_point_mm)},
            {"axis_direction", vec(g.axis_direction)},
            {"tip_along_axis_mm", g.tip_along_axis_mm},
            {"placement", g.placement},
            {"initial_gap_mm", g.initial_gap_mm},
            {"travel_direction", vec(g.travel_direction)},
            {"max_placement_shift_mm", g.max_placement_shift_mm},
            {"trajectory", trajectory},
            {"contact",
             {{"node_set", g.contact_node_set},
              {"surface_subdivision", g.surface_subdivision},
              {"surface_shape", contact::surface_shape_name(g.surface_shape)},
              {"friction_coefficient", g.contact.friction_coefficient},
              {"activation_margin_mm", g.contact.activation_margin_mm},
              {"reach_margin_mm", g.contact.reach_margin_mm},
              {"start_penetration_tolerance_mm", g.contact.start_penetration_tolerance_mm}}}}}};
  if (s.needle.enabled) {
    const NeedleScenarioSettings& n = s.needle;
    nlohmann::json keyframes = nlohmann::json::array();
    for (const auto& [key, angle] : n.rotation) keyframes.push_back({key, angle});
    out["needle"] = {{"enabled", n.enabled},
                     {"diameter_mm", n.diameter_mm},
                     {"young_modulus_kpa", n.young_modulus_kpa},
                     {"poisson_ratio", n.poisson_ratio},
                     {"length_mm", n.length_mm},
                     {"element_length_mm", n.element_length_mm},
                     {"bevel_angle_deg", n.bevel_angle_deg},
                     {"kappa_bevel_per_mm", n.kappa_bevel_per_mm},
                     {"shaft_friction_mN_per_mm", n.shaft_friction_mN_per_mm},
                     {"speed_mm_s", n.speed_mm_s},
                     {"start_time_s", n.start_time_s},
                     {"depth_mm", n.depth_mm},
                     {"point_spacing_mm", n.point_spacing_mm},
                     {"sliding_spacing_mm", n.sliding_spacing_mm},
                     {"tube_radius_mm", n.tube_radius_mm},
                     {"axis", n.axis ? vec(*n.axis) : nlohmann::json()},
                     {"aim_at_target", n.aim_at_target},
                     {"tip_start_mm", n.tip_start_mm ? vec(*n.tip_start_mm) : nlohmann::json()},
                     {"bevel_side", vec(n.bevel_side)},
                     {"along_guide_mm", n.along_guide_mm},
                     {"inside_guide_mm", n.inside_guide_mm},
                     {"rotation", {{"key", n.rotation_key}, {"keyframes", keyframes}}}};
  }
  return out;
}

void apply_phantom_geometry(ScenarioSettings& settings, const fs::path& phantom_json) {
  const nlohmann::json j = pipeline::read_json_file(phantom_json);
  const std::string source = phantom_json.string();
  PROSTASIM_CHECK(j.contains("geometry") && j["geometry"].contains("rectal_axis_point_mm") &&
                      j["geometry"].contains("rectal_axis_direction"),
                  pipeline::InputError,
                  source + ": no geometry.rectal_axis_point_mm / rectal_axis_direction");
  try {
    const auto p = j["geometry"]["rectal_axis_point_mm"].get<std::vector<double>>();
    const auto d = j["geometry"]["rectal_axis_direction"].get<std::vector<double>>();
    PROSTASIM_CHECK(p.size() == 3 && d.size() == 3, pipeline::InputError, source + ": rectal axis needs 3 components");
    // The phantom's axis is only compared with the pose used: the pose comes from the anatomy,
    // the scenario or a markups file, never silently from here.
    settings.guide.reference_axis_point_mm = Eigen::Vector3d(p[0], p[1], p[2]);
    settings.guide.reference_axis_direction = Eigen::Vector3d(d[0], d[1], d[2]);
    settings.guide.reference_source = source;
  } catch (const nlohmann::json::exception& e) {
    throw pipeline::InputError(source + ": " + e.what());
  }
}

void apply_guide_pose_options(GuideSettings& g, const std::string& pose, const std::vector<double>& point,
                              const std::vector<double>& axis, const std::vector<double>& travel,
                              const std::string& markups_file) {
  auto take = [](const std::vector<double>& v, Eigen::Vector3d& out, const char* option, bool direction) {
    if (v.empty()) return false;
    PROSTASIM_CHECK(v.size() == 3 && std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]), pipeline::UsageError,
                    fmt::format("{} needs three finite numbers", option));
    out = {v[0], v[1], v[2]};
    PROSTASIM_CHECK(!direction || out.norm() > 1e-12, pipeline::UsageError, fmt::format("{} must not be zero", option));
    return true;
  };
  bool scenario = take(point, g.axis_point_mm, "--guide-axis-point-mm", false);
  scenario = take(axis, g.axis_direction, "--guide-axis-direction", true) || scenario;
  scenario = take(travel, g.travel_direction, "--guide-travel-direction", true) || scenario;
  PROSTASIM_CHECK(!(scenario && !markups_file.empty()), pipeline::UsageError,
                  "give the guide pose either as --guide-axis-point-mm/--guide-axis-direction/--guide-travel-direction "
                  "or as --guide-markups, not both");
  if (scenario) g.pose = GuidePoseSource::scenario;
  if (!markups_file.empty()) {
    g.pose = GuidePoseSource::markups;
    g.markups_file = fs::absolute(markups_file).string();
  }
  if (!pose.empty()) {
    const GuidePoseSource asked = guide_pose_source_from_string(pose, "--guide-pose");
    PROSTASIM_CHECK(!(scenario || !markups_file.empty()) || asked == g.pose, pipeline::UsageError,
                    fmt::format("--guide-pose {} conflicts with the pose options given (they make it \"{}\")", pose,
                                to_string(g.pose)));
    g.pose = asked;
  }
  if (g.pose != GuidePoseSource::markups) g.markups_file.clear();
  g.pose_resolved = false;
}

contact::GuideTrajectory make_guide_trajectory(const ScenarioSettings& s) {
  if (s.guide.trajectory_file.empty())
    return contact::GuideTrajectory::ramp(s.guide.distance_mm, s.guide.speed_mm_s, s.guide.start_time_s);
  fs::path file(s.guide.trajectory_file);
  if (file.is_relative() && !s.source_dir.empty() && !fs::exists(file)) file = s.source_dir / file;
  return contact::GuideTrajectory::read_csv(file);
}

}  // namespace prostasim::scenario
