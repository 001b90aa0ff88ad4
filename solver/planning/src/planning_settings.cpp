#include "prostasim/planning/planning_settings.hpp"

#include <cmath>
#include <set>

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::planning {

namespace {

double number(const nlohmann::json& j, const std::string& key, const std::string& source) {
  PROSTASIM_CHECK(j.is_number() && std::isfinite(j.get<double>()), pipeline::InputError,
                  fmt::format("{}: planning.{} must be a finite number", source, key));
  return j.get<double>();
}

Range range(const nlohmann::json& j, const std::string& key, const std::string& source) {
  PROSTASIM_CHECK(j.is_array() && j.size() == 2, pipeline::InputError,
                  fmt::format("{}: planning.{} must be [low, high]", source, key));
  Range r{number(j[0], key, source), number(j[1], key, source)};
  PROSTASIM_CHECK(r.lo <= r.hi, pipeline::InputError,
                  fmt::format("{}: planning.{} = [{}, {}] is empty (low above high)", source, key, r.lo, r.hi));
  return r;
}

}  // namespace

PlanningSettings planning_settings_from_json(const nlohmann::json& section, const std::string& source) {
  PlanningSettings s;
  PROSTASIM_CHECK(section.is_object(), pipeline::InputError, fmt::format("{}: \"planning\" must be an object", source));
  for (const auto& [key, value] : section.items()) {
    if (key == "_comment") continue;
    if (key == "offset_along_mm") s.offset_along_mm = range(value, key, source);
    else if (key == "offset_lateral_mm") s.offset_lateral_mm = range(value, key, source);
    else if (key == "tilt_along_deg") s.tilt_along_deg = range(value, key, source);
    else if (key == "tilt_lateral_deg") s.tilt_lateral_deg = range(value, key, source);
    else if (key == "depth_mm") s.depth_mm = range(value, key, source);
    else if (key == "bevel_range_deg") s.bevel_range_deg = range(value, key, source);
    else if (key == "bevel_deg") s.bevel_deg = number(value, key, source);
    else if (key == "turn_at_depth_mm") {
      if (value.is_null()) s.turn_at_depth_mm.reset();
      else s.turn_at_depth_mm = number(value, key, source);
    } else if (key == "steer_bevel") {
      PROSTASIM_CHECK(value.is_boolean(), pipeline::InputError, fmt::format("{}: planning.steer_bevel must be true or false", source));
      s.steer_bevel = value.get<bool>();
    } else if (key == "avoid") {
      PROSTASIM_CHECK(value.is_array(), pipeline::InputError,
                      fmt::format("{}: planning.avoid must be a list of {{\"organ\", \"margin_mm\"}}", source));
      s.avoid.clear();
      for (const auto& a : value) {
        PROSTASIM_CHECK(a.is_object() && a.contains("organ") && a["organ"].is_string(), pipeline::InputError,
                        fmt::format("{}: every planning.avoid entry needs an \"organ\" name", source));
        AvoidedOrgan o{a["organ"].get<std::string>(), 2.0};
        for (const auto& [k, v] : a.items()) {
          if (k == "organ") continue;
          PROSTASIM_CHECK(k == "margin_mm", pipeline::InputError,
                          fmt::format("{}: unknown key planning.avoid[].{} (allowed: organ, margin_mm)", source, k));
          o.margin_mm = number(v, "avoid[].margin_mm", source);
          PROSTASIM_CHECK(o.margin_mm >= 0.0, pipeline::InputError,
                          fmt::format("{}: planning.avoid[].margin_mm must be >= 0", source));
        }
        s.avoid.push_back(o);
      }
    } else if (key == "tolerance_mm") s.tolerance_mm = number(value, key, source);
    else if (key == "accept_mm") s.accept_mm = number(value, key, source);
    else if (key == "max_iterations") {
      PROSTASIM_CHECK(value.is_number_integer() && value.get<int>() >= 0 && value.get<int>() <= 100, pipeline::InputError,
                      fmt::format("{}: planning.max_iterations must be an integer in [0, 100]", source));
      s.max_iterations = value.get<int>();
    } else {
      throw pipeline::InputError(fmt::format(
          "{}: unknown key planning.{} (allowed: offset_along_mm, offset_lateral_mm, tilt_along_deg, "
          "tilt_lateral_deg, depth_mm, bevel_deg, bevel_range_deg, turn_at_depth_mm, steer_bevel, avoid, "
          "tolerance_mm, accept_mm, max_iterations)",
          source, key));
    }
  }
  PROSTASIM_CHECK(s.tolerance_mm > 0.0 && s.accept_mm >= s.tolerance_mm, pipeline::InputError,
                  fmt::format("{}: planning.tolerance_mm must be > 0 and planning.accept_mm >= it", source));
  PROSTASIM_CHECK(s.depth_mm.lo > 0.0, pipeline::InputError, fmt::format("{}: planning.depth_mm must start above 0", source));
  PROSTASIM_CHECK(std::abs(s.tilt_along_deg.lo) < 80.0 && std::abs(s.tilt_along_deg.hi) < 80.0 &&
                      std::abs(s.tilt_lateral_deg.lo) < 80.0 && std::abs(s.tilt_lateral_deg.hi) < 80.0,
                  pipeline::InputError, fmt::format("{}: planning tilts must stay within (-80, 80) deg", source));
  PROSTASIM_CHECK(s.bevel_range_deg.contains(s.bevel_deg), pipeline::InputError,
                  fmt::format("{}: planning.bevel_deg {} is outside planning.bevel_range_deg", source, s.bevel_deg));
  return s;
}

PlanningScenario planning_scenario_from_json(nlohmann::json document, const std::string& source,
                                             const std::filesystem::path& source_dir) {
  PlanningScenario out;
  out.source = source;
  PROSTASIM_CHECK(document.is_object(), pipeline::InputError, fmt::format("{}: a scenario file is a JSON object", source));
  if (document.contains("planning")) {
    out.planning = planning_settings_from_json(document["planning"], source);
    document.erase("planning");
  }
  out.scenario = scenario::scenario_settings_from_json(document, source);
  out.scenario.source_dir = source_dir;
  PROSTASIM_CHECK(out.scenario.needle.enabled, pipeline::InputError,
                  fmt::format("{}: the scenario has no \"needle\" section: planning needs the insertion", source));
  const double max_depth = out.scenario.needle.length_mm;
  PROSTASIM_CHECK(out.planning.depth_mm.hi < max_depth, pipeline::InputError,
                  fmt::format("{}: planning.depth_mm reaches {} mm, the needle is only {} mm long", source,
                              out.planning.depth_mm.hi, max_depth));
  return out;
}

PlanningScenario read_planning_scenario(const std::filesystem::path& path) {
  return planning_scenario_from_json(pipeline::read_json_file(path), path.string(), path.parent_path());
}

nlohmann::json to_json(const PlanningSettings& s) {
  auto r = [](const Range& x) { return nlohmann::json::array({x.lo, x.hi}); };
  nlohmann::json avoid = nlohmann::json::array();
  for (const auto& a : s.avoid) avoid.push_back({{"organ", a.organ}, {"margin_mm", a.margin_mm}});
  return {{"offset_along_mm", r(s.offset_along_mm)},
          {"offset_lateral_mm", r(s.offset_lateral_mm)},
          {"tilt_along_deg", r(s.tilt_along_deg)},
          {"tilt_lateral_deg", r(s.tilt_lateral_deg)},
          {"depth_mm", r(s.depth_mm)},
          {"bevel_deg", s.bevel_deg},
          {"bevel_range_deg", r(s.bevel_range_deg)},
          {"turn_at_depth_mm", s.turn_at_depth_mm ? nlohmann::json(*s.turn_at_depth_mm) : nlohmann::json(nullptr)},
          {"steer_bevel", s.steer_bevel},
          {"avoid", avoid},
          {"tolerance_mm", s.tolerance_mm},
          {"accept_mm", s.accept_mm},
          {"max_iterations", s.max_iterations}};
}

}  // namespace prostasim::planning
