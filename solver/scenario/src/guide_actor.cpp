#include "prostasim/scenario/guide_actor.hpp"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>

#include <fmt/format.h>

#include "prostasim/contact/marker_embedding.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/scenario/guide_pose.hpp"

namespace prostasim::scenario {

double nearest_point_distance_mm(const contact::GuideGeometry& guide, const Eigen::Vector3d& offset_mm,
                                 const std::vector<contact::SurfacePoint>& points, int* which) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < points.size(); ++i) {
    const double d = contact::guide_signed_distance(guide, offset_mm, points[i].position_mm).signed_distance_mm;
    if (d < best) {
      best = d;
      if (which) *which = static_cast<int>(i);
    }
  }
  return best;
}

namespace {
std::string describe_point(const contact::SurfacePoint& p) {
  return fmt::format("({:.2f}, {:.2f}, {:.2f}) mm", p.position_mm.x(), p.position_mm.y(), p.position_mm.z());
}
}  // namespace

double touch_shift_mm(const contact::GuideGeometry& guide, const Eigen::Vector3d& travel,
                      const std::vector<contact::SurfacePoint>& points, double gap_mm, double max_shift_mm,
                      double tolerance_mm) {
  PROSTASIM_CHECK(!points.empty(), pipeline::InputError, "no tissue surface points to place the guide against");
  int which = 0;
  const double start = nearest_point_distance_mm(guide, Eigen::Vector3d::Zero(), points, &which);
  PROSTASIM_CHECK(start >= -tolerance_mm, pipeline::InputError,
                  fmt::format("the guide starts inside the tissue: surface point {} is {:.3f} mm "
                              "inside it (tolerance {} mm)", describe_point(points[which]), -start,
                              tolerance_mm));
  if (start <= gap_mm) return 0.0;
  // March forward to the first contact, then bisect: the nearest distance may rise again behind
  // the guide, so only the first crossing counts.
  const double step = 0.25;
  double lo = 0.0, hi = -1.0;
  for (double s = step; s <= max_shift_mm + 1e-12; s += step) {
    if (nearest_point_distance_mm(guide, s * travel, points) <= gap_mm) {
      hi = s;
      break;
    }
    lo = s;
  }
  PROSTASIM_CHECK(hi > 0.0, pipeline::InputError,
                  fmt::format("the guide meets no tissue within {} mm along its travel direction: "
                              "check its pose", max_shift_mm));
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (nearest_point_distance_mm(guide, mid * travel, points) <= gap_mm ? hi : lo) = mid;
  }
  return lo;
}

GuideActor::GuideActor(contact::GuideGeometry geometry, const Eigen::Vector3d& travel_direction,
                       contact::GuideTrajectory trajectory, std::vector<contact::SurfacePoint> candidates,
                       GuideContactOptions options)
    : geometry_(geometry), trajectory_(std::move(trajectory)), options_(options) {
  geometry_.validate("guide");
  PROSTASIM_CHECK(travel_direction.allFinite() && travel_direction.norm() > 1e-12, pipeline::InputError,
                  "guide travel direction must be a non-zero vector");
  travel_ = travel_direction.normalized();
  PROSTASIM_CHECK(options.friction_coefficient >= 0.0 && std::isfinite(options.friction_coefficient),
                  pipeline::InputError, "guide friction coefficient must be non-negative");
  // Keep the points the guide can reach anywhere along its trajectory.
  double lo = 0.0, hi = 0.0;
  for (double d : trajectory_.displacements()) {
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  std::vector<double> depths;
  for (double d = lo; d < hi; d += 0.25) depths.push_back(d);
  depths.push_back(hi);
  for (auto& p : candidates) {
    double nearest = std::numeric_limits<double>::infinity();
    for (double d : depths)
      nearest = std::min(nearest, contact::guide_signed_distance(geometry_, d * travel_, p.position_mm).signed_distance_mm);
    if (nearest < options.reach_margin_mm) candidates_.push_back(std::move(p));
  }
  lambda_normal_.assign(candidates_.size(), 0.0);
  lambda_tangent_.assign(candidates_.size(), Eigen::Vector2d::Zero());
  depth_mm_ = previous_depth_mm_ = trajectory_.displacement_mm(0.0);
}

std::vector<int> GuideActor::constraint_nodes() const {
  std::vector<int> nodes;
  for (const auto& p : candidates_) nodes.insert(nodes.end(), p.nodes.begin(), p.nodes.end());
  std::sort(nodes.begin(), nodes.end());
  nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
  return nodes;
}

Eigen::Vector3d GuideActor::point_displacement(const TissueBackend& tissue, const contact::SurfacePoint& p,
                                               State state) const {
  Eigen::Vector3d u = Eigen::Vector3d::Zero();
  for (std::size_t a = 0; a < p.nodes.size(); ++a) {
    const int n = p.nodes[a];
    u += p.weights[a] * (state == State::committed ? tissue.committed_displacement(n)
                         : state == State::current ? tissue.displacement(n)
                                                   : tissue.linearisation_displacement(n));
  }
  return u;
}

void GuideActor::initialize(const TissueBackend& tissue) {
  depth_mm_ = previous_depth_mm_ = trajectory_.displacement_mm(tissue.time_s());
  int which = -1;
  const double nearest = nearest_point_distance_mm(geometry_, offset_mm(), candidates_, &which);
  PROSTASIM_CHECK(which < 0 || nearest >= -options_.start_penetration_tolerance_mm, pipeline::InputError,
                  fmt::format("the guide starts inside the tissue: surface point {} is {:.3f} mm "
                              "inside it (tolerance {} mm)", describe_point(candidates_[which]),
                              -nearest, options_.start_penetration_tolerance_mm));
  max_penetration_mm_ = worst_penetration_mm_ = std::max(0.0, -nearest);
}

void GuideActor::begin_step(double time_next_s) {
  previous_depth_mm_ = depth_mm_;
  depth_mm_ = trajectory_.displacement_mm(time_next_s);
}

void GuideActor::add_constraints(const TissueBackend& tissue, ConstraintAssembly& rows) {
  rows_.clear();
  const int base = rows.rows();
  const Eigen::Vector3d offset = offset_mm();
  const Eigen::Vector3d guide_step = (depth_mm_ - previous_depth_mm_) * travel_;
  const double mu = options_.friction_coefficient;
  for (std::size_t i = 0; i < candidates_.size(); ++i) {
    const contact::SurfacePoint& p = candidates_[i];
    bool movable = false;
    for (int n : p.nodes) movable = movable || !tissue.is_fixed(n);
    if (!movable) continue;
    const Eigen::Vector3d u_ref = point_displacement(tissue, p, State::committed);
    const Eigen::Vector3d u_free = point_displacement(tissue, p, State::current);
    const Eigen::Vector3d u_lin = point_displacement(tissue, p, State::linearisation);  // the distance's linearisation
    const contact::GuideDistance d = contact::guide_signed_distance(geometry_, offset, p.position_mm + u_lin);
    const double gap = d.signed_distance_mm + d.normal.dot(u_free - u_lin);
    if (gap >= options_.activation_margin_mm) continue;
    ActiveRow r;
    r.candidate = static_cast<int>(i);
    r.normal = d.normal;
    const int normal_row = rows.add_row(contact::ConstraintKind::unilateral, gap, lambda_normal_[i]);
    r.first_row = normal_row - base;
    rows.set_tissue_term(normal_row, p.nodes, p.weights, d.normal);
    if (mu > 0.0) {
      const Eigen::Vector3d any = std::abs(d.normal.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
      r.t1 = d.normal.cross(any).normalized();
      r.t2 = d.normal.cross(r.t1);
      const Eigen::Vector3d slip = (u_free - u_ref) - guide_step;
      for (int k = 0; k < 2; ++k) {
        const Eigen::Vector3d& t = k == 0 ? r.t1 : r.t2;
        const int row = rows.add_row(contact::ConstraintKind::friction, t.dot(slip), lambda_tangent_[i][k], normal_row, mu);
        rows.set_tissue_term(row, p.nodes, p.weights, t);
      }
    }
    rows_.push_back(r);
  }
}

void GuideActor::apply_multipliers(const TissueBackend&, const Eigen::VectorXd& lambda) {
  std::fill(lambda_normal_.begin(), lambda_normal_.end(), 0.0);
  for (auto& t : lambda_tangent_) t.setZero();
  force_.setZero();
  active_ = 0;
  min_lambda_ = 0.0;
  bool first = true;
  for (const auto& r : rows_) {
    const double ln = lambda[r.first_row];
    lambda_normal_[r.candidate] = ln;
    force_ += ln * r.normal;
    min_lambda_ = first ? ln : std::min(min_lambda_, ln);
    first = false;
    if (ln > 0.0) ++active_;
    if (options_.friction_coefficient > 0.0) {
      const Eigen::Vector2d lt(lambda[r.first_row + 1], lambda[r.first_row + 2]);
      lambda_tangent_[r.candidate] = lt;
      force_ += lt[0] * r.t1 + lt[1] * r.t2;
    }
  }
  peak_force_mN_ = std::max(peak_force_mN_, force_.norm());
}

void GuideActor::end_step(const TissueBackend& tissue) {
  double nearest = std::numeric_limits<double>::infinity();
  const Eigen::Vector3d offset = offset_mm();
  for (const auto& p : candidates_)
    nearest = std::min(nearest, contact::guide_signed_distance(geometry_, offset,
                                                      p.position_mm + point_displacement(tissue, p, State::committed))
                                    .signed_distance_mm);
  max_penetration_mm_ = candidates_.empty() ? 0.0 : std::max(0.0, -nearest);
  worst_penetration_mm_ = std::max(worst_penetration_mm_, max_penetration_mm_);
}

ActorValues GuideActor::step_values() const {
  return {{"guide_depth_mm", depth_mm_},
          {"contact_force_mN", force_.norm()},
          {"contact_force_along_travel_mN", force_.dot(travel_)},
          {"active_contacts", static_cast<double>(active_)},
          {"max_penetration_mm", max_penetration_mm_}};
}

nlohmann::json GuideActor::summary() const {
  return {{"candidate_points", candidates_.size()},
          {"final_depth_mm", depth_mm_},
          {"final_contact_force_mN", force_.norm()},
          {"peak_contact_force_mN", peak_force_mN_},
          {"final_active_contacts", active_},
          {"final_max_penetration_mm", max_penetration_mm_},
          {"worst_penetration_mm", worst_penetration_mm_},
          {"friction_coefficient", options_.friction_coefficient}};
}

const char* to_string(GuidePoseSource source) {
  switch (source) {
    case GuidePoseSource::anatomy: return "anatomy";
    case GuidePoseSource::scenario: return "scenario";
    case GuidePoseSource::markups: return "markups";
  }
  return "?";
}

GuidePoseSource guide_pose_source_from_string(const std::string& text, const std::string& where) {
  if (text == "anatomy") return GuidePoseSource::anatomy;
  if (text == "scenario") return GuidePoseSource::scenario;
  if (text == "markups") return GuidePoseSource::markups;
  throw pipeline::InputError(fmt::format("{}: guide pose \"{}\" is not one of anatomy, scenario, markups", where, text));
}

namespace {
std::string vec3(const Eigen::Vector3d& v) { return fmt::format("({:.2f}, {:.2f}, {:.2f})", v.x(), v.y(), v.z()); }

// What the error messages say about the pose: which it was and where to change it.
std::string pose_hint(const GuideSettings& g) {
  std::string source = g.pose_report.is_object() && g.pose_report.contains("source")
                           ? g.pose_report["source"].get<std::string>()
                           : to_string(g.pose);
  std::string hint = fmt::format(
      "guide pose from the {}: axis point {} mm, axis {}, travel {}, tip {} mm beyond the point, "
      "radius {} mm; set guide.axis_point_mm, guide.axis_direction and guide.travel_direction in the "
      "scenario file (prostasim-simulate --guide-axis-point-mm/--guide-axis-direction/"
      "--guide-travel-direction), or a Slicer line in guide.markups_file (--guide-markups)",
      source, vec3(g.axis_point_mm), vec3(g.axis_direction), vec3(g.travel_direction), g.tip_along_axis_mm,
      g.radius_mm);
  if (g.pose_report.is_object() && g.pose_report.contains("lumen_radius_mm")) {
    const double lumen = g.pose_report["lumen_radius_mm"].get<double>();
    if (lumen < g.radius_mm)
      hint += fmt::format("; the rectal lumen (radius {:.1f} mm near the guide) is narrower than the guide: "
                          "lower guide.radius_mm", lumen);
  }
  return hint;
}
}  // namespace

GuidePlacement place_guide(const ScenarioModel& model, const GuideSettings& settings) {
  GuideSettings g = settings;
  if (!g.pose_resolved) {
    ScenarioSettings s;
    s.guide = g;
    s.needle.enabled = false;
    resolve_scenario_pose(model, s, false);
    g = s.guide;
  }
  GuidePlacement out;
  out.pose = g.pose_report;
  out.geometry.radius_mm = g.radius_mm;
  out.geometry.length_mm = g.length_mm;
  out.geometry.axis = g.axis_direction;
  out.geometry.validate("guide");
  out.geometry.tip_mm = g.axis_point_mm + g.tip_along_axis_mm * out.geometry.axis;
  const auto& nodes = model.node_set(g.contact_node_set);
  PROSTASIM_CHECK(!nodes.empty(), pipeline::InputError,
                  fmt::format("{}: node set \"{}\" is empty: no surface for the guide to press ({})",
                              model.source, g.contact_node_set, pose_hint(g)));
  out.surface = contact::sample_surface_points(model.mesh, contact::boundary_triangles(model.mesh, nodes), g.surface_subdivision,
                                               g.surface_shape);
  PROSTASIM_CHECK(!out.surface.empty(), pipeline::InputError,
                  fmt::format("{}: node set \"{}\" spans no boundary triangle", model.source,
                              g.contact_node_set));
  PROSTASIM_CHECK(g.travel_direction.allFinite() && g.travel_direction.norm() > 1e-12, pipeline::InputError,
                  "guide travel_direction is zero");
  const Eigen::Vector3d travel = g.travel_direction.normalized();
  out.travel_direction = travel;
  // A guide buried in tissue touches no surface point and would press nothing (0 contacts, 0 mN):
  // its tip centre must lie outside every tetrahedron (in the lumen or outside the body), at the
  // given pose and after placement.
  const contact::TetLocator locator(model.mesh);
  auto refuse_if_buried = [&](const contact::GuideGeometry& geometry) {
    const auto inside = locator.locate(geometry.tip_centre_mm(), 0.0);
    if (!inside || inside->projection_distance_mm != 0.0) return;
    const int organ = model.mesh.tet_organ[static_cast<std::size_t>(inside->tet)];
    const auto name = model.mesh.organ_names.find(organ);
    throw pipeline::InputError(fmt::format(
        "{}: the guide lies inside the tissue: its tip centre {} mm is in tetrahedron {} ({}), so it "
        "touches no tissue surface ({})",
        model.source, vec3(geometry.tip_centre_mm()), inside->tet,
        name != model.mesh.organ_names.end() ? name->second : fmt::format("organ {}", organ), pose_hint(g)));
  };
  refuse_if_buried(out.geometry);
  if (g.placement == "touch") {
    try {
      out.shift_mm = touch_shift_mm(out.geometry, travel, out.surface, g.initial_gap_mm,
                                    g.max_placement_shift_mm, g.contact.start_penetration_tolerance_mm);
    } catch (const pipeline::InputError& e) {
      throw pipeline::InputError(fmt::format("{}: {} ({})", model.source, e.what(), pose_hint(g)));
    }
    out.geometry.tip_mm += out.shift_mm * travel;
    refuse_if_buried(out.geometry);
  } else {
    const double start = nearest_point_distance_mm(out.geometry, Eigen::Vector3d::Zero(), out.surface);
    PROSTASIM_CHECK(start >= -g.contact.start_penetration_tolerance_mm, pipeline::InputError,
                    fmt::format("{}: the guide starts inside the tissue: a surface point is {:.3f} mm inside it ({})",
                                model.source, -start, pose_hint(g)));
  }
  return out;
}

}  // namespace prostasim::scenario
