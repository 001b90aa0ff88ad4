#include "prostasim/scenario/guide_pose.hpp"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <set>

#include <Eigen/Eigenvalues>
#include <fmt/format.h>

#include "prostasim/contact/marker_embedding.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/slicer_markups.hpp"

namespace prostasim::scenario {
namespace {

nlohmann::json vec(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }
std::string text(const Eigen::Vector3d& v) { return fmt::format("({:.2f}, {:.2f}, {:.2f})", v.x(), v.y(), v.z()); }

const char* const kSettings =
    "guide.axis_point_mm, guide.axis_direction and guide.travel_direction in the scenario file "
    "(prostasim-simulate --guide-axis-point-mm/--guide-axis-direction/--guide-travel-direction), or a "
    "Slicer line in guide.markups_file (--guide-markups)";

// u without its component along the unit axis a, normalised; zero when (nearly) parallel.
Eigen::Vector3d orthogonal_unit(const Eigen::Vector3d& u, const Eigen::Vector3d& a) {
  const Eigen::Vector3d v = u - u.dot(a) * a;
  return v.norm() > 1e-9 * std::max(1.0, u.norm()) ? Eigen::Vector3d(v.normalized()) : Eigen::Vector3d::Zero();
}

std::vector<Eigen::Vector3d> node_positions(const ScenarioModel& model, const std::string& node_set) {
  std::vector<Eigen::Vector3d> out;
  const auto it = model.node_sets.sets.find(node_set);
  if (it == model.node_sets.sets.end()) return out;
  for (int n : it->second) out.push_back(model.mesh.nodes[static_cast<std::size_t>(n)]);
  return out;
}

// Mean distance from the axis line (through q along a) of the points within 10 mm of q along it
// (all points when none is that near).
double radius_near(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& q, const Eigen::Vector3d& a) {
  double sum = 0.0, all = 0.0;
  int count = 0;
  for (const auto& x : points) {
    const Eigen::Vector3d d = x - q;
    const double r = (d - d.dot(a) * a).norm();
    all += r;
    if (std::abs(d.dot(a)) <= 10.0) {
      sum += r;
      ++count;
    }
  }
  if (count > 0) return sum / count;
  return points.empty() ? 0.0 : all / static_cast<double>(points.size());
}

// A model without a lumen (a prostate-only mask in a margin box, a map without a rectum): the
// guide presses the outer boundary from behind (posterior, -y in RAS) below the prostate's
// centre, its axis along z as in the rectum, its tip 15 mm above the centre.
GuidePose posterior_boundary_pose(const ScenarioModel& model, const GuideSettings& g, const std::string& why) {
  const meshing::TetMesh& mesh = model.mesh;
  const auto prostate = organ_centroid_mm(mesh, "prostate");
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double y_min = std::numeric_limits<double>::infinity();
  for (const auto& x : mesh.nodes) {
    centre += x;
    y_min = std::min(y_min, x.y());
  }
  PROSTASIM_CHECK(!mesh.nodes.empty(), pipeline::InputError, model.source + ": empty mesh, nowhere to place the guide");
  centre /= static_cast<double>(mesh.nodes.size());
  if (prostate) centre = *prostate;
  GuidePose p;
  p.source = GuidePoseSource::anatomy;
  p.contact_node_set = "outer_boundary";
  p.axis_direction = Eigen::Vector3d::UnitZ();
  p.travel_direction = Eigen::Vector3d::UnitY();
  p.axis_point_mm = {centre.x(), y_min - g.radius_mm - 1.0, centre.z() + 15.0 - g.tip_along_axis_mm};
  p.description = fmt::format(
      "{}: the guide presses the posterior outer boundary below the {} centroid {} mm (to place it "
      "yourself set {})",
      why, prostate ? "prostate" : "mesh", text(centre), kSettings);
  p.details["fallback"] = "posterior outer boundary";
  p.details["reason"] = why;
  p.details[prostate ? "prostate_centroid_mm" : "mesh_centroid_mm"] = vec(centre);
  return p;
}

GuidePose anatomy_pose(const ScenarioModel& model, const GuideSettings& g) {
  const std::vector<Eigen::Vector3d> lumen = node_positions(model, g.contact_node_set);
  const std::optional<LumenAxis> axis = lumen_axis(model, g.contact_node_set);
  if (!axis) {
    const bool has_set = model.node_sets.sets.count(g.contact_node_set) > 0;
    const std::string why =
        fmt::format("the model has no rectal lumen (node set \"{}\" {}: the segmentation has no rectal_wall "
                    "around an unlabelled lumen)",
                    g.contact_node_set, has_set ? fmt::format("has {} nodes", lumen.size()) : "is missing");
    PROSTASIM_CHECK(g.contact_node_set == "rectal_lumen", pipeline::InputError,
                    fmt::format("{}: {}; set guide.contact.node_set or {}", model.source, why, kSettings));
    return posterior_boundary_pose(model, g, why);
  }
  GuidePose p;
  p.source = GuidePoseSource::anatomy;
  p.contact_node_set = g.contact_node_set;
  std::string notes;
  Eigen::Vector3d a = axis->direction;
  if (axis->elongation < 1.2) {
    // A blob, not a tube: its principal axis is noise. The rectum runs inferior-superior.
    a = Eigen::Vector3d::UnitZ();
    notes += fmt::format("; the lumen is not elongated (principal spread ratio {:.2f} < 1.2): its axis is "
                         "taken as +z (superior)", axis->elongation);
  }
  std::optional<Eigen::Vector3d> prostate = organ_centroid_mm(model.mesh, "prostate");
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  if (prostate) {
    target = *prostate;
  } else {
    double volume = 0.0;
    for (const auto& [id, name] : model.mesh.organ_names)
      if (const auto c = organ_centroid_mm(model.mesh, name)) {
        target += *c;
        volume += 1.0;
      }
    PROSTASIM_CHECK(volume > 0, pipeline::InputError, model.source + ": no organ in the mesh to aim the guide at");
    target /= volume;
    notes += "; the model has no prostate: the guide aims at the mean organ centroid";
  }
  // The axis point nearest the target, kept below the lumen's closed end by the tip and 1 mm.
  const double wanted = (target - axis->centre_mm).dot(a);
  const double top = axis->along_max_mm - g.tip_along_axis_mm - 1.0;
  const double along = std::max(axis->along_min_mm, std::min(wanted, top));
  if (along != wanted)
    notes += fmt::format("; the point nearest the target lies {:.1f} mm beyond the lumen's end: the guide is "
                         "held {:.1f} mm lower",
                         wanted - top, wanted - along);
  p.axis_point_mm = axis->centre_mm + along * a;
  p.axis_direction = a;
  // A lumen is a cavity its wall surrounds: the guide's tip centre on the axis lies in no
  // tetrahedron. Where the rectal wall's faces to the unlabelled region are its outer surface
  // instead (a solid stand-in reaching the body's surface: the sphere of 3D Slicer's
  // SegmentationOverlapping, whose exposed cap gave a "lumen" of 117 nodes with the guide buried
  // in the sphere), those faces are no lumen, and the guide presses from behind like on a map
  // without one.
  const Eigen::Vector3d tip_centre = p.axis_point_mm + (g.tip_along_axis_mm - g.radius_mm) * a;
  const auto buried = contact::TetLocator(model.mesh).locate(tip_centre, 0.0);
  if (buried && buried->projection_distance_mm == 0.0) {
    const auto organ = model.mesh.organ_names.find(model.mesh.tet_organ[static_cast<std::size_t>(buried->tet)]);
    return posterior_boundary_pose(
        model, g,
        fmt::format("the {} nodes of \"{}\" enclose no lumen (their axis runs through the tissue: the guide's "
                    "tip centre there, {} mm, lies inside the {}; they are the outer surface of a solid organ)",
                    axis->nodes, g.contact_node_set, text(tip_centre),
                    organ != model.mesh.organ_names.end() ? organ->second : std::string("tissue")));
  }
  p.travel_direction = orthogonal_unit(target - p.axis_point_mm, a);
  PROSTASIM_CHECK(p.travel_direction.norm() > 0.5 && (target - p.axis_point_mm).norm() > 1.0, pipeline::InputError,
                  fmt::format("{}: the {} centroid {} mm lies on the rectal lumen's axis: no direction toward "
                              "it; set {}",
                              model.source, prostate ? "prostate" : "organ", text(target), kSettings));
  p.target_mm = target;
  const double radius = radius_near(lumen, p.axis_point_mm, a);
  p.description = fmt::format(
      "rectal lumen axis from {} nodes of \"{}\" (radius {:.1f} mm near the guide), nearest point to the {} "
      "centroid {} mm{}",
      axis->nodes, g.contact_node_set, radius, prostate ? "prostate" : "organ", text(target), notes);
  p.details["lumen_nodes"] = axis->nodes;
  p.details["lumen_centre_mm"] = vec(axis->centre_mm);
  p.details["lumen_axis"] = vec(a);
  p.details["lumen_elongation"] = axis->elongation;
  p.details["lumen_radius_mm"] = radius;
  p.details[prostate ? "prostate_centroid_mm" : "organ_centroid_mm"] = vec(target);
  return p;
}

GuidePose markups_pose(const ScenarioModel& model, const GuideSettings& g) {
  PROSTASIM_CHECK(!g.markups_file.empty(), pipeline::InputError,
                  "guide.pose is \"markups\" but guide.markups_file is not set (prostasim-simulate --guide-markups)");
  const segmentation::EntryAndDirection line = segmentation::read_entry_and_direction(g.markups_file);
  GuidePose p;
  p.source = GuidePoseSource::markups;
  const auto lumen = lumen_axis(model, g.contact_node_set);
  p.contact_node_set = lumen ? g.contact_node_set : "outer_boundary";
  p.travel_direction = line.direction.normalized();
  const Eigen::Vector3d axis_hint = lumen && lumen->elongation >= 1.2 ? lumen->direction : g.axis_direction.normalized();
  p.axis_direction = orthogonal_unit(axis_hint, p.travel_direction);
  PROSTASIM_CHECK(p.axis_direction.norm() > 0.5, pipeline::InputError,
                  fmt::format("{}: the direction {} runs along the guide's axis {}: the needle leaves the guide "
                              "sideways, so draw the line across the rectal wall",
                              line.source, text(p.travel_direction), text(axis_hint)));
  if (p.axis_direction.z() < 0.0 && std::abs(axis_hint.z()) > 1e-9) p.axis_direction = -p.axis_direction;
  // The guide's front (the side the needle leaves) at the entry point.
  const Eigen::Vector3d tip_centre = line.entry_ras_mm - g.radius_mm * p.travel_direction;
  p.axis_point_mm = tip_centre - (g.tip_along_axis_mm - g.radius_mm) * p.axis_direction;
  p.description = fmt::format("Slicer markups {}: entry {} mm, direction {}; guide axis {} ({})", line.source,
                              text(line.entry_ras_mm), text(p.travel_direction), text(p.axis_direction),
                              lumen ? "the rectal lumen's, across the direction" : "the scenario's, across the direction");
  p.details["markups_file"] = g.markups_file;
  p.details["markup"] = line.source;
  p.details["entry_mm"] = vec(line.entry_ras_mm);
  return p;
}

}  // namespace

std::optional<LumenAxis> lumen_axis(const ScenarioModel& model, const std::string& node_set) {
  const std::vector<Eigen::Vector3d> points = node_positions(model, node_set);
  if (points.size() < 4) return std::nullopt;
  LumenAxis axis;
  axis.nodes = static_cast<int>(points.size());
  for (const auto& x : points) axis.centre_mm += x;
  axis.centre_mm /= static_cast<double>(points.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const auto& x : points) covariance += (x - axis.centre_mm) * (x - axis.centre_mm).transpose();
  covariance /= static_cast<double>(points.size());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(covariance);
  // Eigenvalues ascending: the last is the principal direction.
  Eigen::Vector3d a = eigen.eigenvectors().col(2).normalized();
  // Superior (+z in RAS), where the rectum runs from the anus; the sign of an eigenvector is
  // arbitrary, so fix it (and by the largest component when the axis lies in the axial plane).
  int largest = 0;
  a.cwiseAbs().maxCoeff(&largest);
  if (a.z() < -1e-9 || (std::abs(a.z()) <= 1e-9 && a[largest] < 0.0)) a = -a;
  axis.direction = a;
  const double l1 = std::max(0.0, eigen.eigenvalues()[2]), l2 = std::max(0.0, eigen.eigenvalues()[1]);
  axis.elongation = l2 > 0.0 ? std::sqrt(l1 / l2) : std::numeric_limits<double>::infinity();
  axis.along_min_mm = std::numeric_limits<double>::infinity();
  axis.along_max_mm = -std::numeric_limits<double>::infinity();
  for (const auto& x : points) {
    const double s = (x - axis.centre_mm).dot(a);
    axis.along_min_mm = std::min(axis.along_min_mm, s);
    axis.along_max_mm = std::max(axis.along_max_mm, s);
  }
  return axis;
}

std::optional<Eigen::Vector3d> organ_centroid_mm(const meshing::TetMesh& mesh, const std::string& organ) {
  int id = -1;
  for (const auto& [key, name] : mesh.organ_names)
    if (name == organ) id = key;
  if (id < 0) return std::nullopt;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double volume = 0.0;
  for (std::size_t t = 0; t < mesh.tets.size(); ++t) {
    if (mesh.tet_organ[t] != id) continue;
    const auto& n = mesh.tets[t];
    const Eigen::Vector3d x0 = mesh.nodes[static_cast<std::size_t>(n[0])];
    const double v = std::abs((mesh.nodes[static_cast<std::size_t>(n[1])] - x0)
                                  .cross(mesh.nodes[static_cast<std::size_t>(n[2])] - x0)
                                  .dot(mesh.nodes[static_cast<std::size_t>(n[3])] - x0)) / 6.0;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int a : n) c += 0.25 * mesh.nodes[static_cast<std::size_t>(a)];
    sum += v * c;
    volume += v;
  }
  if (!(volume > 0.0)) return std::nullopt;
  return Eigen::Vector3d(sum / volume);
}

nlohmann::json GuidePose::to_json() const {
  nlohmann::json j = {{"source", to_string(source)},
                      {"axis_point_mm", vec(axis_point_mm)},
                      {"axis_direction", vec(axis_direction)},
                      {"travel_direction", vec(travel_direction)},
                      {"contact_node_set", contact_node_set},
                      {"target_mm", target_mm ? vec(*target_mm) : nlohmann::json()},
                      {"description", description}};
  for (const auto& [key, value] : details.items()) j[key] = value;
  return j;
}

GuidePose resolve_guide_pose(const ScenarioModel& model, const GuideSettings& g) {
  switch (g.pose) {
    case GuidePoseSource::anatomy: return anatomy_pose(model, g);
    case GuidePoseSource::markups: return markups_pose(model, g);
    case GuidePoseSource::scenario: break;
  }
  GuidePose p;
  p.source = GuidePoseSource::scenario;
  PROSTASIM_CHECK(g.axis_direction.allFinite() && g.axis_direction.norm() > 1e-12 && g.travel_direction.allFinite() &&
                      g.travel_direction.norm() > 1e-12,
                  pipeline::InputError, "guide.axis_direction and guide.travel_direction must be non-zero vectors");
  p.axis_point_mm = g.axis_point_mm;
  p.axis_direction = g.axis_direction.normalized();
  p.travel_direction = g.travel_direction.normalized();
  p.contact_node_set = g.contact_node_set;
  p.description = "as the scenario gives it (guide.axis_point_mm, guide.axis_direction, guide.travel_direction)";
  const bool no_lumen = g.contact_node_set == "rectal_lumen" && !lumen_axis(model, g.contact_node_set);
  if (no_lumen) {
    p.contact_node_set = "outer_boundary";
    p.description += "; the model has no rectal lumen: the guide presses the outer boundary";
  }
  return p;
}

void resolve_scenario_pose(const ScenarioModel& model, ScenarioSettings& settings, bool print) {
  GuideSettings& g = settings.guide;
  if (!g.enabled || g.pose_resolved) return;
  const GuidePose pose = resolve_guide_pose(model, g);
  g.axis_point_mm = pose.axis_point_mm;
  g.axis_direction = pose.axis_direction;
  g.travel_direction = pose.travel_direction;
  g.contact_node_set = pose.contact_node_set;
  g.pose_resolved = true;
  g.pose_report = pose.to_json();
  g.pose_report["tip_along_axis_mm"] = g.tip_along_axis_mm;
  g.pose_report["radius_mm"] = g.radius_mm;
  if (g.reference_axis_point_mm && g.reference_axis_direction) {
    // How far the known axis is from the one used: distance of its point from the line, angle.
    const Eigen::Vector3d d = *g.reference_axis_point_mm - pose.axis_point_mm;
    const Eigen::Vector3d a = pose.axis_direction;
    const double distance = (d - d.dot(a) * a).norm();
    const double angle = std::acos(std::min(1.0, std::abs(a.dot(g.reference_axis_direction->normalized())))) *
                         180.0 / M_PI;
    g.pose_report["reference_axis"] = {{"source", g.reference_source},
                                       {"axis_point_mm", vec(*g.reference_axis_point_mm)},
                                       {"axis_direction", vec(*g.reference_axis_direction)},
                                       {"distance_from_used_axis_mm", distance},
                                       {"angle_to_used_axis_deg", angle}};
  }
  std::string needle_line;
  NeedleScenarioSettings& n = settings.needle;
  if (n.enabled) {
    const bool fixed_guide = make_guide_trajectory(settings).max_abs_displacement_mm() == 0.0;
    nlohmann::json needle = nlohmann::json::object();
    if (n.aim_at_target && !n.axis && !n.tip_start_mm && pose.target_mm && fixed_guide) {
      // From the guide's tip section (where the needle leaves it) toward the target.
      const GuidePlacement placed = place_guide(model, g);
      const Eigen::Vector3d from = placed.geometry.tip_centre_mm() - n.along_guide_mm * placed.geometry.axis;
      const Eigen::Vector3d aim = *pose.target_mm - from;
      PROSTASIM_CHECK(aim.norm() > 1.0, pipeline::InputError,
                      fmt::format("{}: the needle's target {} mm is inside the guide's tip", model.source,
                                  text(*pose.target_mm)));
      n.axis = aim.normalized();
      needle = {{"source", "aimed from the guide's tip at the target"},
                {"from_mm", vec(from)},
                {"target_mm", vec(*pose.target_mm)}};
    } else {
      needle = {{"source", n.axis ? "needle.axis of the scenario" : "the guide's travel direction"}};
      if (pose.target_mm) needle["target_mm"] = vec(*pose.target_mm);
    }
    needle["axis"] = vec(n.axis.value_or(g.travel_direction).normalized());
    g.pose_report["needle"] = needle;
    needle_line = fmt::format("; needle {} along {}", needle["source"].get<std::string>(),
                              text(n.axis.value_or(g.travel_direction).normalized()));
  }
  if (print)
    std::cout << fmt::format("guide pose ({}): axis point {} mm, axis {}, travel {}, contact \"{}\"; {}{}\n",
                             to_string(pose.source), text(pose.axis_point_mm), text(pose.axis_direction),
                             text(pose.travel_direction), pose.contact_node_set, pose.description, needle_line);
  if (print && g.pose_report.contains("reference_axis"))
    std::cout << fmt::format("guide pose: {}'s rectal axis is {:.2f} mm and {:.2f} deg from it (not used)\n",
                             g.reference_source,
                             g.pose_report["reference_axis"]["distance_from_used_axis_mm"].get<double>(),
                             g.pose_report["reference_axis"]["angle_to_used_axis_deg"].get<double>());
}

}  // namespace prostasim::scenario
