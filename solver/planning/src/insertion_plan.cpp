#include "prostasim/planning/insertion_plan.hpp"

#include <cmath>

#include <Eigen/Geometry>
#include <fmt/format.h>

#include "prostasim/contact/guide.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/scenario/scenario_simulation.hpp"

namespace prostasim::planning {

namespace {
constexpr double kDegree = 3.14159265358979323846 / 180.0;
}

const char* variable_name(int variable) {
  switch (variable) {
    case offset_along: return "offset_along_mm";
    case offset_lateral: return "offset_lateral_mm";
    case tilt_along: return "tilt_along_deg";
    case tilt_lateral: return "tilt_lateral_deg";
    case depth: return "depth_mm";
    case bevel: return "bevel_deg";
    default: return "?";
  }
}

Range variable_range(const PlanningSettings& s, int variable) {
  switch (variable) {
    case offset_along: return s.offset_along_mm;
    case offset_lateral: return s.offset_lateral_mm;
    case tilt_along: return s.tilt_along_deg;
    case tilt_lateral: return s.tilt_lateral_deg;
    case depth: return s.depth_mm;
    case bevel: return s.bevel_range_deg;
    default: throw pipeline::UsageError(fmt::format("no plan variable {}", variable));
  }
}

GuideFrame make_guide_frame(const scenario::ScenarioModel& model, const scenario::ScenarioSettings& settings) {
  PROSTASIM_CHECK(settings.guide.enabled, pipeline::InputError,
                  fmt::format("scenario \"{}\": the planner needs the guide (its entry points are on it)", settings.name));
  const contact::GuideTrajectory trajectory = scenario::make_guide_trajectory(settings);
  PROSTASIM_CHECK(trajectory.max_abs_displacement_mm() == 0.0, pipeline::InputError,
                  fmt::format("scenario \"{}\": the planner needs a fixed guide (guide.trajectory.distance_mm = 0)",
                              settings.name));
  GuideFrame f;
  f.placement = scenario::place_guide(model, settings.guide);
  const contact::GuideGeometry& g = f.placement.geometry;
  const scenario::NeedleScenarioSettings& n = settings.needle;
  f.axis = n.axis.value_or(settings.guide.travel_direction).normalized();
  f.centre = g.tip_centre_mm() - n.along_guide_mm * g.axis;
  const Eigen::Vector3d along = g.axis - g.axis.dot(f.axis) * f.axis;
  PROSTASIM_CHECK(along.norm() > 1e-3, pipeline::InputError,
                  fmt::format("scenario \"{}\": the needle axis runs along the guide axis: no guide plane to plan in",
                              settings.name));
  f.along = along.normalized();
  f.lateral = f.axis.cross(f.along).normalized();
  f.inside_guide_mm = n.inside_guide_mm;
  return f;
}

Eigen::Vector3d insertion_direction(const GuideFrame& f, const PlanVariables& p) {
  return (f.axis + std::tan(p[tilt_along] * kDegree) * f.along + std::tan(p[tilt_lateral] * kDegree) * f.lateral)
      .normalized();
}

Eigen::Vector3d tip_start_mm(const GuideFrame& f, const PlanVariables& p) {
  const contact::GuideGeometry& g = f.placement.geometry;
  const Eigen::Vector3d c = f.centre + p[offset_along] * f.along + p[offset_lateral] * f.lateral;
  const Eigen::Vector3d d = insertion_direction(f, p);
  auto excess = [&](double s) {
    return contact::guide_signed_distance(g, Eigen::Vector3d::Zero(), c + s * d).signed_distance_mm + f.inside_guide_mm;
  };
  PROSTASIM_CHECK(excess(0.0) < 0.0, pipeline::InputError,
                  fmt::format("entry offset ({:.2f}, {:.2f}) mm (along, lateral) lies outside the guide (radius {} mm): "
                              "narrow planning.offset_along_mm / offset_lateral_mm",
                              p[offset_along], p[offset_lateral], g.radius_mm));
  // The guide is convex: the line leaves it once. Bisection on the exit (inside_guide_mm deep).
  double lo = 0.0, hi = 4.0 * g.radius_mm + 1.0;
  while (excess(hi) < 0.0) hi *= 2.0;
  for (int k = 0; k < 80; ++k) {
    const double mid = 0.5 * (lo + hi);
    (excess(mid) < 0.0 ? lo : hi) = mid;
  }
  return c + lo * d;
}

scenario::NeedleActorSettings needle_settings_for_plan(const scenario::ScenarioSettings& settings, const GuideFrame& f,
                                                       const PlanVariables& p) {
  const contact::GuideTrajectory trajectory = scenario::make_guide_trajectory(settings);
  scenario::NeedleActorSettings a = scenario::needle_actor_settings(settings, &f.placement, trajectory);
  a.axis = insertion_direction(f, p);
  a.base_mm = tip_start_mm(f, p) - a.needle.length_mm * a.axis;
  a.depth_mm = p[depth];
  std::vector<prostasim::needle::RotationKeyframe> keys;
  if (p[bevel] != 0.0 || p.turn_at_depth_mm) keys.push_back({0.0, p[bevel]});
  if (p.turn_at_depth_mm) {
    keys.push_back({*p.turn_at_depth_mm, p[bevel]});
    keys.push_back({*p.turn_at_depth_mm, p[bevel] + 180.0});
  }
  a.rotation = prostasim::needle::RotationSchedule(prostasim::needle::RotationSchedule::Key::depth_mm, keys);
  return a;
}

PlanVariables straight_line_plan(const GuideFrame& f, const PlanningSettings& s, const Eigen::Vector3d& target,
                                 double bevel_deg) {
  PlanVariables p;
  p[bevel] = bevel_deg;
  p.turn_at_depth_mm = s.turn_at_depth_mm;
  const Eigen::Vector3d r = target - f.centre;
  const double h = r.dot(f.axis);
  PROSTASIM_CHECK(h > 0.0, pipeline::InputError,
                  fmt::format("target ({:.2f}, {:.2f}, {:.2f}) mm lies behind the guide (not in the insertion direction)",
                              target.x(), target.y(), target.z()));
  const double wanted[2] = {r.dot(f.along), r.dot(f.lateral)};
  const int offsets[2] = {offset_along, offset_lateral};
  const int tilts[2] = {tilt_along, tilt_lateral};
  bool tilted[2] = {false, false};
  for (int k = 0; k < 2; ++k) {
    const Range range = variable_range(s, offsets[k]);
    p[offsets[k]] = range.clamp(wanted[k]);
    tilted[k] = p[offsets[k]] != wanted[k];
  }
  // Aim from the exit point (which moves with the direction): fixed-point passes until it stays.
  for (int pass = 0; pass < 100 && (tilted[0] || tilted[1]); ++pass) {
    const Eigen::Vector3d w = target - tip_start_mm(f, p);
    const Eigen::Vector3d e[2] = {f.along, f.lateral};
    double change = 0.0;
    for (int k = 0; k < 2; ++k)
      if (tilted[k]) {
        const double t = variable_range(s, tilts[k]).clamp(std::atan(w.dot(e[k]) / w.dot(f.axis)) / kDegree);
        change = std::max(change, std::abs(t - p[tilts[k]]));
        p[tilts[k]] = t;
      }
    if (change < 1e-12) break;
  }
  p[depth] = (target - tip_start_mm(f, p)).norm();
  return p;
}

nlohmann::json to_json(const PlanVariables& p) {
  nlohmann::json j = nlohmann::json::object();
  for (int i = 0; i < plan_variable_count; ++i) j[variable_name(i)] = p[i];
  j["turn_at_depth_mm"] = p.turn_at_depth_mm ? nlohmann::json(*p.turn_at_depth_mm) : nlohmann::json(nullptr);
  return j;
}

}  // namespace prostasim::planning
