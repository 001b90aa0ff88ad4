#include "prostasim/scenario/needle_actor.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include <fmt/format.h>

#include "prostasim/needle/beam_element.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::scenario {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kMaxTwistStepRad = 15.0 * kPi / 180.0;

Eigen::Vector3d unit(const Eigen::Vector3d& v, const std::string& what) {
  PROSTASIM_CHECK(v.allFinite() && v.norm() > 1e-12, pipeline::InputError, what + " must be a non-zero vector");
  return v.normalized();
}

// Closest point of segment [a, a + t * len] (len < 0: a ray) to x: parameter along t.
double segment_parameter(const Eigen::Vector3d& a, const Eigen::Vector3d& t, double len,
                         const Eigen::Vector3d& x, bool clamp_start) {
  double s = (x - a).dot(t);
  if (clamp_start) s = std::max(s, 0.0);
  if (len >= 0.0) s = std::min(s, len);
  return s;
}

}  // namespace

prostasim::needle::NeedleBeam make_needle_beam(const NeedleActorSettings& s) {
  const Eigen::Vector3d axis = unit(s.axis, "needle axis");
  return prostasim::needle::NeedleBeam(s.needle, prostasim::needle::straight_needle_nodes(s.needle, s.base_mm, axis), s.bevel_side);
}

NeedleActor::NeedleActor(NeedleActorSettings settings, const meshing::TetMesh& mesh)
    : settings_(std::move(settings)),
      needle_(make_needle_beam(settings_)),
      path_(needle_.tip_position(), needle_.guide_axis(), Eigen::Vector3d::UnitX().cross(needle_.guide_axis()).norm() > 0.1
                                                              ? Eigen::Vector3d::UnitX()
                                                              : Eigen::Vector3d::UnitY(),
            0.0),
      mesh_(&mesh),
      locator_(mesh) {
  const NeedleActorSettings& s = settings_;
  PROSTASIM_CHECK(std::isfinite(s.speed_mm_s) && s.speed_mm_s > 0.0, pipeline::InputError,
                  "needle: insertion speed_mm_s must be positive");
  PROSTASIM_CHECK(std::isfinite(s.depth_mm) && s.depth_mm > 0.0, pipeline::InputError, "needle: depth_mm must be positive");
  PROSTASIM_CHECK(std::isfinite(s.start_time_s) && s.start_time_s >= 0.0, pipeline::InputError,
                  "needle: start_time_s must be >= 0");
  PROSTASIM_CHECK(s.depth_mm <= s.needle.length_mm, pipeline::InputError,
                  fmt::format("needle: depth {} mm would push the base into the tissue (needle length {} mm)",
                              s.depth_mm, s.needle.length_mm));
  PROSTASIM_CHECK(std::isfinite(s.shaft_friction_mN_per_mm) && s.shaft_friction_mN_per_mm >= 0.0, pipeline::InputError,
                  fmt::format("needle: shaft_friction_mN_per_mm = {} must be >= 0 (force per inserted length, mN/mm)",
                              s.shaft_friction_mN_per_mm));
  needle_friction_load_ = Eigen::VectorXd::Zero(needle_.dof_count());
  const Eigen::Vector3d axis = needle_.guide_axis();
  const Eigen::Vector3d side = prostasim::needle::beam_frame(axis, s.bevel_side).col(1);
  PROSTASIM_CHECK(s.bevel_side.cross(axis).norm() > 1e-6 * s.bevel_side.norm(), pipeline::InputError,
                  "needle: bevel_side must not be parallel to the needle axis");

  // 1. The entry point: where the axis beyond the tip first enters a tetrahedron.
  const Eigen::Vector3d tip = needle_.tip_position();
  auto inside = [&](const Eigen::Vector3d& x) { return locator_.locate(x, 0.0).has_value(); };
  PROSTASIM_CHECK(!inside(tip - s.surface_tolerance_mm * axis), pipeline::InputError,
                  fmt::format("needle: the tip ({:.3f}, {:.3f}, {:.3f}) mm starts inside the tissue; it must start "
                              "at the surface or in the guide",
                              tip.x(), tip.y(), tip.z()));
  const double step = 0.1;
  double outside_s = -s.surface_tolerance_mm, inside_s = -1.0;
  for (double d = -s.surface_tolerance_mm; d <= s.needle.length_mm; d += step) {
    if (inside(tip + d * axis)) {
      inside_s = d;
      break;
    }
    outside_s = d;
  }
  PROSTASIM_CHECK(inside_s >= -s.surface_tolerance_mm, pipeline::InputError,
                  fmt::format("needle: the axis from the tip ({:.3f}, {:.3f}, {:.3f}) mm along ({:.3f}, {:.3f}, {:.3f}) "
                              "meets no tissue within the needle length {} mm",
                              tip.x(), tip.y(), tip.z(), axis.x(), axis.y(), axis.z(), s.needle.length_mm));
  for (int k = 0; k < 40 && inside_s - outside_s > 1e-7; ++k) {
    const double mid = 0.5 * (inside_s + outside_s);
    (inside(tip + mid * axis) ? inside_s : outside_s) = mid;
  }
  gap_mm_ = std::max(0.0, inside_s);
  entry_mm_ = tip + inside_s * axis;
  travel_mm_ = gap_mm_ + s.depth_mm;
  PROSTASIM_CHECK(travel_mm_ <= s.needle.length_mm, pipeline::InputError,
                  fmt::format("needle: the tissue is {:.3f} mm beyond the tip; with {} mm of insertion the base "
                              "(needle length {} mm) would enter the tissue",
                              gap_mm_, s.depth_mm, s.needle.length_mm));
  path_ = prostasim::needle::CutPath(entry_mm_, axis, side, s.kappa_bevel_per_mm, s.point_spacing_mm);

  // 2. The needle turned to its start angle.
  const double angle0 = s.rotation.angle_rad_at(schedule_key(0.0, s.start_time_s));
  needle_.set_base_target({0.0, angle0});
  needle_.solve_static(Eigen::VectorXd::Zero(needle_.dof_count()));
  path_.set_needle_angle(angle0);

  // 3. The rigid-medium path must stay in the mesh to the full depth; its tetrahedra's nodes are
  // the ones the rows will use (prefetched by the tissue).
  prostasim::needle::CutPath predicted = path_;
  std::set<int> nodes;
  std::vector<Eigen::Vector3d> polyline{predicted.tip_point()};
  const double ds = 0.25;
  for (double depth = 0.0; depth < s.depth_mm - 1e-12;) {
    const double next = std::min(s.depth_mm, depth + ds);
    const double t0 = s.start_time_s + (gap_mm_ + depth) / s.speed_mm_s;
    const double t1 = s.start_time_s + (gap_mm_ + next) / s.speed_mm_s;
    const bool by_depth = s.rotation.key() == prostasim::needle::RotationSchedule::Key::depth_mm;
    predicted.advance(next - depth, s.rotation, by_depth ? depth : t0, by_depth ? next : t1);
    depth = next;
    const Eigen::Vector3d p = predicted.tip_point();
    const auto e = locator_.locate(p, s.locate_tolerance_mm);
    PROSTASIM_CHECK(e.has_value(), pipeline::InputError,
                    fmt::format("needle: the insertion leaves the mesh at depth {:.2f} mm (point ({:.3f}, {:.3f}, "
                                "{:.3f}) mm); reduce depth_mm (asked {} mm) or move the entry",
                                depth, p.x(), p.y(), p.z(), s.depth_mm));
    for (int n : e->nodes) nodes.insert(n);
    polyline.push_back(p);
  }
  PROSTASIM_CHECK(std::isfinite(s.tube_radius_mm) && s.tube_radius_mm >= 0.0, pipeline::InputError,
                  "needle: tube_radius_mm must be >= 0");
  // Whole tetrahedra that reach into the tube around the rigid-medium path and the straight
  // line (the path in tissue lies between: the softer the tissue, the straighter), so any point
  // within the tube lies in a declared element. A tetrahedron reaches in when its centroid is
  // within the radius plus the tetrahedron's own reach (its farthest vertex from the centroid).
  // Why its reach: with the centroid alone, a tube narrower than the tetrahedra missed the
  // neighbours of the path's own ones (the 3D Slicer thorax maps' 35,000 tetrahedra of 17 mm
  // over 22 L: the tip left an 8 mm tube at 57 mm depth, a few millimetres off the path).
  const std::size_t arc_points = polyline.size();
  polyline.push_back(entry_mm_);
  polyline.push_back(entry_mm_ + s.depth_mm * axis);
  for (const auto& tet : mesh.tets) {
    const Eigen::Vector3d x =
        0.25 * (mesh.nodes[tet[0]] + mesh.nodes[tet[1]] + mesh.nodes[tet[2]] + mesh.nodes[tet[3]]);
    double reach = 0.0;
    for (int n : tet) reach = std::max(reach, (mesh.nodes[n] - x).norm());
    for (std::size_t k = 0; k + 1 < polyline.size(); ++k) {
      if (k + 1 == arc_points) continue;  // no segment between the two polylines
      const Eigen::Vector3d t = polyline[k + 1] - polyline[k];
      const double u = std::clamp((x - polyline[k]).dot(t) / t.squaredNorm(), 0.0, 1.0);
      if ((x - polyline[k] - u * t).norm() <= s.tube_radius_mm + reach) {
        for (int n : tet) nodes.insert(n);
        break;
      }
    }
  }
  const auto e0 = locator_.locate(entry_mm_ + 1e-6 * axis, s.locate_tolerance_mm);
  PROSTASIM_CHECK(e0.has_value(), pipeline::InternalError, "needle: the entry point is not in the mesh");
  for (int n : e0->nodes) nodes.insert(n);
  predicted_nodes_.assign(nodes.begin(), nodes.end());
  declared_.assign(mesh.nodes.size(), 0);
  for (int n : predicted_nodes_) declared_[n] = 1;
}

double NeedleActor::advance_at(double time_s) const {
  return std::clamp(settings_.speed_mm_s * (time_s - settings_.start_time_s), 0.0, travel_mm_);
}

double NeedleActor::depth_at_advance(double advance_mm) const { return std::max(0.0, advance_mm - gap_mm_); }

double NeedleActor::schedule_key(double advance_mm, double time_s) const {
  return settings_.rotation.key() == prostasim::needle::RotationSchedule::Key::depth_mm ? depth_at_advance(advance_mm)
                                                                              : time_s;
}

Eigen::Vector3d NeedleActor::point_position(const TissueBackend& tissue, const contact::EmbeddedPoint& p,
                                            bool committed) const {
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  for (int a = 0; a < 4; ++a) {
    const int n = p.nodes[a];
    x += p.weights[a] * (mesh_->nodes[n] + (committed ? tissue.committed_displacement(n) : tissue.displacement(n)));
  }
  return x;
}

contact::EmbeddedPoint NeedleActor::embed(const TissueBackend& tissue, const Eigen::Vector3d& x, const std::string& what) const {
  // The reference position X with X + u(X) = x (fixed point; u varies slowly over a tetrahedron).
  Eigen::Vector3d reference = x;
  std::optional<contact::EmbeddedPoint> e;
  for (int k = 0; k < 4; ++k) {
    e = locator_.locate(reference, settings_.locate_tolerance_mm);
    PROSTASIM_CHECK(e.has_value(), pipeline::InputError,
                    fmt::format("needle: {} ({:.3f}, {:.3f}, {:.3f}) mm lies outside the mesh: the insertion goes "
                                "beyond the tissue",
                                what, x.x(), x.y(), x.z()));
    for (int n : e->nodes)
      PROSTASIM_CHECK(declared_[n], pipeline::InputError,
                      fmt::format("needle: {} left the tube of {} mm around the rigid-medium path whose "
                                  "tissue nodes were declared; raise tube_radius_mm",
                                  what, settings_.tube_radius_mm));
    Eigen::Vector3d u = Eigen::Vector3d::Zero();
    for (int a = 0; a < 4; ++a) u += e->weights[a] * tissue.committed_displacement(e->nodes[a]);
    const Eigen::Vector3d next = x - u;
    if ((next - reference).norm() < 1e-9) break;
    reference = next;
  }
  return *e;
}

void NeedleActor::initialize(const TissueBackend& tissue) {
  PathNode entry;
  entry.point = embed(tissue, entry_mm_ + 1e-6 * needle_.guide_axis(), "the entry point");
  entry.cut_mm = path_.entry_point();
  entry.current_mm = point_position(tissue, entry.point, true);
  entry.tip_axis = needle_.guide_axis();
  entry.depth_mm = 0.0;
  nodes_ = {entry};
  committed_u_ = [&tissue](int n) { return tissue.committed_displacement(n); };
  time_s_ = tissue.time_s();
  last_.time_s = time_s_;
  last_.tip_mm = needle_.tip_position();
  trajectory_ = {last_};
}

Eigen::Vector3d NeedleActor::tip_line_direction() const {
  // The needle's tip axis when the anchor was cut, turned toward the current bevel side by half
  // the arc cut since: the chord of Webster's arc. Why the needle's axis and not the chord of
  // the last path points: points 0.5-1 mm apart displaced differently by the tissue give chords
  // that swing by tenths of a radian, and the tip line with them; the stiff wire's axis is smooth.
  const PathNode& anchor = nodes_.back();
  const Eigen::Vector3d b = prostasim::needle::beam_frame(anchor.tip_axis, needle_.tip_frame().col(1)).col(1);
  // The turn is that of one path interval at most (point_spacing_mm): a step that cuts further
  // (1 s steps cut 1 mm, twice the default spacing) is cut in pieces of at most the spacing, each
  // turned by kappa * piece / 2 from the tip axis, which the step knows only at its start, so the
  // pieces are parallel. Without the cap the turn per anchor grows with the step's cut and the
  // deflection with the time step (docs/needle_friction.md, "Step size").
  const double cut = std::min(std::max(0.0, last_.depth_mm - anchor.depth_mm), settings_.point_spacing_mm);
  const double half_turn = 0.5 * settings_.kappa_bevel_per_mm * cut;
  return std::cos(half_turn) * anchor.tip_axis + std::sin(half_turn) * b;
}

Eigen::Vector3d NeedleActor::reference_of(const contact::EmbeddedPoint& p) const {
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  for (int a = 0; a < 4; ++a) x += p.weights[a] * mesh_->nodes[p.nodes[a]];
  return x;
}

void NeedleActor::build_rows(const NodeDisplacement& u, const Eigen::VectorXd& dq, double depth_mm,
                             std::vector<Row>& rows, Eigen::VectorXd& gaps) const {
  rows.clear();
  std::vector<double> g;
  if (depth_mm <= 0.0) {
    gaps.resize(0);
    return;
  }
  const double length = settings_.needle.length_mm;
  const int tip = needle_.node_count() - 1;
  const int last = static_cast<int>(nodes_.size()) - 1;
  const Eigen::Vector3d d = tip_line_direction();
  const Eigen::Vector3d side = path_.bevel_side();
  // Segment choice and normals from the start-of-step path (see tip_line_direction). The tissue
  // term of a sliding row is the material point under the node's projection (interpolated in
  // the reference configuration between the segment's ends and located in its tetrahedron), so
  // the row follows the tissue there exactly, not only at the segment's start.
  std::vector<Eigen::Vector3d> geometry;
  for (const PathNode& n : nodes_) geometry.push_back(n.current_mm);
  auto position = [&](const contact::EmbeddedPoint& e) {
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    for (int k = 0; k < 4; ++k) x += e.weights[k] * (mesh_->nodes[e.nodes[k]] + u(e.nodes[k]));
    return x;
  };
  auto add = [&](int i, int a, const contact::EmbeddedPoint& e, const Eigen::Vector3d& tangent, const Eigen::Vector3d& x) {
    const Eigen::Matrix3d frame = prostasim::needle::beam_frame(tangent, side);
    const Eigen::Vector3d on_path = position(e);
    for (int c = 1; c <= 2; ++c) {
      rows.push_back({i, a, e, frame.col(c)});
      g.push_back(frame.col(c).dot(x - on_path));
    }
  };
  double last_arc = std::numeric_limits<double>::infinity();
  for (int i = tip; i >= 1; --i) {
    const double inside = depth_mm - (length - needle_.arc_length_mm(i));
    if (inside <= 1e-6) break;
    if (i != tip && last_arc - needle_.arc_length_mm(i) < settings_.sliding_spacing_mm - 1e-9) continue;
    last_arc = needle_.arc_length_mm(i);
    const Eigen::Vector3d x = needle_.position(i) + dq.segment<3>(6 * i);
    if (i == tip) {
      add(i, last, nodes_[last].point, d, x);
      continue;
    }
    // Closest segment of the polyline and the tip line (a ray from the last point).
    double best = std::numeric_limits<double>::infinity(), best_s = 0.0, best_len = -1.0;
    int best_a = last;
    Eigen::Vector3d best_t = d;
    for (int a = 0; a <= last; ++a) {
      Eigen::Vector3d t = d;
      double len = -1.0;
      if (a < last) {
        const Eigen::Vector3d chord = geometry[a + 1] - geometry[a];
        len = chord.norm();
        if (len < 1e-12) continue;
        t = chord / len;
      }
      const double s = segment_parameter(geometry[a], t, len, x, true);
      const double dist = (x - geometry[a] - s * t).norm();
      if (dist < best) {
        best = dist;
        best_a = a;
        best_t = t;
        best_s = s;
        best_len = len;
      }
    }
    contact::EmbeddedPoint e = nodes_[best_a].point;
    if (best_a < last && best_len > 0.0 && best_s > 0.0) {
      const double f = best_s / best_len;
      const Eigen::Vector3d reference =
          (1.0 - f) * reference_of(nodes_[best_a].point) + f * reference_of(nodes_[best_a + 1].point);
      const auto located = locator_.locate(reference, settings_.locate_tolerance_mm);
      bool declared = located.has_value();
      if (declared)
        for (int n : located->nodes) declared = declared && declared_[n];
      if (declared) e = *located;
    }
    add(i, best_a, e, best_t, x);
  }
  gaps = Eigen::Map<const Eigen::VectorXd>(g.data(), static_cast<Eigen::Index>(g.size()));
}

void NeedleActor::begin_step(double time_next_s) {
  auto carrier = [this](double t) { return settings_.carrier_advance_mm ? settings_.carrier_advance_mm(t) : 0.0; };
  const double advance_prev = advance_mm_;
  const double advance = advance_at(time_next_s);
  const double depth = depth_at_advance(advance);
  const double cut = depth - path_.length_mm();
  const bool by_depth = settings_.rotation.key() == prostasim::needle::RotationSchedule::Key::depth_mm;
  if (cut > 1e-12) {
    const double begin = std::max(advance_prev, gap_mm_);
    const double key_begin = by_depth ? path_.length_mm() : time_s_ + (begin - advance_prev) / settings_.speed_mm_s;
    path_.advance(cut, settings_.rotation, key_begin, by_depth ? depth : time_next_s);
  } else {
    path_.set_needle_angle(settings_.rotation.angle_rad_at(schedule_key(advance, time_next_s)));
  }

  // A large turn of the base is made in sub-steps against the path as it stands (tissue frozen),
  // the last piece with the coupled step: one linearised beam step cannot follow a large spin.
  const double twist_from = needle_.base_pose().twist_rad;
  const double twist_to = settings_.rotation.angle_rad_at(schedule_key(advance, time_next_s));
  const int pieces =
      std::max(1, static_cast<int>(std::ceil(std::abs(twist_to - twist_from) / kMaxTwistStepRad - 1e-12)));
  // The sub-steps keep the previous step's friction (the needle stays balanced against it).
  const Eigen::VectorXd held_load = needle_friction_load_;
  for (int k = 1; k < pieces; ++k) {
    needle_.set_base_target({advance_prev + carrier(time_s_), twist_from + (twist_to - twist_from) * k / pieces});
    Eigen::VectorXd dq = needle_.free_motion(held_load);
    std::vector<Row> rows;
    Eigen::VectorXd gaps;
    build_rows(committed_u_, dq, depth_at_advance(advance_prev), rows, gaps);
    if (!rows.empty()) {
      std::vector<prostasim::needle::NeedleNodeDirection> dirs;
      for (const Row& r : rows) dirs.push_back({r.needle_node, r.normal});
      const auto h = needle_.constraint_rows(dirs);
      const Eigen::MatrixXd c = needle_.compliance(h);
      const Eigen::MatrixXd w = h * c;
      dq += c * w.partialPivLu().solve(-gaps);  // gaps already include the free motion
    }
    needle_.apply_increment(dq);
  }
  needle_.set_base_target({advance + carrier(time_next_s), twist_to});
  last_.advance_mm = advance;
  last_.depth_mm = depth;
  last_.time_s = time_next_s;
  compute_friction(depth);
  dq_free_ = needle_.free_motion(needle_friction_load_);
}

void NeedleActor::compute_friction(double depth_mm) {
  friction_.clear();
  needle_friction_load_.setZero(needle_.dof_count());
  const double f = settings_.shaft_friction_mN_per_mm;
  if (f <= 0.0 || depth_mm <= 0.0 || nodes_.empty()) return;
  const int last = static_cast<int>(nodes_.size()) - 1;
  const Eigen::Vector3d d = tip_line_direction();
  auto chord = [&](int a) -> Eigen::Vector3d {  // unit chord a -> a + 1, or the tip line if degenerate
    const Eigen::Vector3d c = nodes_[a + 1].current_mm - nodes_[a].current_mm;
    return c.norm() > 1e-12 ? Eigen::Vector3d(c.normalized()) : d;
  };
  const double length = settings_.needle.length_mm;
  const int needle_nodes = needle_.node_count();
  for (int a = 0; a <= last; ++a) {
    // The cut length the point stands for: half of each neighbouring interval, and for the last
    // point the cut beyond it up to the tip (sums to depth_mm exactly).
    double represented = 0.0;
    if (a > 0) represented += 0.5 * (nodes_[a].depth_mm - nodes_[a - 1].depth_mm);
    if (a < last)
      represented += 0.5 * (nodes_[a + 1].depth_mm - nodes_[a].depth_mm);
    else
      represented += depth_mm - nodes_[a].depth_mm;
    if (represented <= 0.0) continue;
    Eigen::Vector3d t = d;
    if (last > 0 && a == 0) t = chord(0);
    if (a > 0 && a < last) {
      const Eigen::Vector3d mean = chord(a - 1) + chord(a);
      t = mean.norm() > 1e-12 ? Eigen::Vector3d(mean.normalized()) : d;
    }
    FrictionLoad load{nodes_[a].point, t, f * represented};
    friction_.push_back(load);
    // The opposite force on the needle at its material point beside the path point: arc length
    // from the base L - (depth - d_a), shared linearly between the two nodes around it.
    const double arc = std::clamp(length - (depth_mm - nodes_[a].depth_mm), 0.0, length);
    int i = 0;
    while (i + 2 < needle_nodes && needle_.arc_length_mm(i + 1) < arc) ++i;
    const double h = needle_.arc_length_mm(i + 1) - needle_.arc_length_mm(i);
    const double theta = h > 0.0 ? std::clamp((arc - needle_.arc_length_mm(i)) / h, 0.0, 1.0) : 1.0;
    needle_friction_load_.segment<3>(6 * i) -= (1.0 - theta) * load.force_mN * t;
    needle_friction_load_.segment<3>(6 * (i + 1)) -= theta * load.force_mN * t;
  }
}

Eigen::Vector3d NeedleActor::row_force_on_tissue_mN() const {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int r = 0; r < static_cast<int>(rows_.size()) && r < lambda_.size(); ++r) sum -= lambda_[r] * rows_[r].normal;
  return sum;
}

Eigen::Vector3d NeedleActor::friction_force_on_tissue_mN() const {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const FrictionLoad& l : friction_) sum += l.force_mN * l.direction;
  return sum;
}

void NeedleActor::add_constraints(const TissueBackend& tissue, ConstraintAssembly& assembly) {
  Eigen::VectorXd gaps;
  build_rows([&](int n) { return tissue.displacement(n); }, dq_free_, last_.depth_mm, rows_, gaps);
  const int m = static_cast<int>(rows_.size());
  const int first = assembly.rows();
  for (const FrictionLoad& l : friction_)
    assembly.add_load({l.point.nodes.begin(), l.point.nodes.end()}, {l.point.weights.begin(), l.point.weights.end()},
                      l.direction, l.force_mN);
  if (m == 0) {
    needle_compliance_.resize(needle_.dof_count(), 0);
    return;
  }
  std::vector<prostasim::needle::NeedleNodeDirection> dirs;
  for (const Row& r : rows_) dirs.push_back({r.needle_node, r.normal});
  const auto h = needle_.constraint_rows(dirs);
  needle_compliance_ = needle_.compliance(h);
  Eigen::MatrixXd block = h * needle_compliance_;

  const int loads = static_cast<int>(friction_.size());
  std::vector<TissueTerm> local(m + loads);
  for (int r = 0; r < m + loads; ++r) {
    const contact::EmbeddedPoint& e = r < m ? rows_[r].point : friction_[r - m].point;
    local[r].row = r;
    local[r].count = 4;
    local[r].nodes = e.nodes;
    local[r].weights = e.weights;
    local[r].direction = r < m ? Eigen::Vector3d(-rows_[r].normal) : friction_[r - m].direction;
  }
  // Why const_cast: the runner owns the tissue as a mutable object and asks it for the same
  // rows' compliance next; computing it here (cached responses) lets the needle's bilateral rows
  // be solved directly, where Gauss-Seidel crawls on nearly redundant rows 2 mm apart.
  Eigen::VectorXd warm;
  if (loads == 0) {
    const Eigen::MatrixXd w = const_cast<TissueBackend&>(tissue).compliance(local, m) + block;
    warm = w.partialPivLu().solve(-gaps);
  } else {
    // The friction loads shift the rows' free values by the tissue's response to them.
    const Eigen::MatrixXd all = const_cast<TissueBackend&>(tissue).compliance(local, m + loads);
    Eigen::VectorXd forces(loads);
    for (int k = 0; k < loads; ++k) forces[k] = friction_[k].force_mN;
    const Eigen::MatrixXd w = all.topLeftCorner(m, m) + block;
    warm = w.partialPivLu().solve(-(gaps + all.topRightCorner(m, loads) * forces));
  }
  for (int r = 0; r < m; ++r) {
    const int row = assembly.add_row(contact::ConstraintKind::bilateral, gaps[r], warm.allFinite() ? warm[r] : 0.0);
    const contact::EmbeddedPoint& e = rows_[r].point;
    assembly.set_tissue_term(row, {e.nodes.begin(), e.nodes.end()}, {e.weights.begin(), e.weights.end()},
                             -rows_[r].normal);
  }
  assembly.add_actor_block(first, std::move(block));
}

void NeedleActor::apply_multipliers(const TissueBackend& tissue, const Eigen::VectorXd& lambda) {
  (void)tissue;
  Eigen::VectorXd dq = dq_free_;
  if (lambda.size() > 0) dq += needle_compliance_ * lambda;
  needle_.apply_increment(dq);
  lambda_ = lambda;
  if (lambda.size() == 0) lambda_.resize(0);
}

std::vector<Eigen::Vector3d> NeedleActor::path_points_mm() const {
  std::vector<Eigen::Vector3d> p;
  for (const PathNode& n : nodes_) p.push_back(n.current_mm);
  return p;
}

double NeedleActor::shaft_offset_mm(const TissueBackend& tissue) const {
  std::vector<Row> rows;
  Eigen::VectorXd gaps;
  build_rows([&](int n) { return tissue.committed_displacement(n); }, Eigen::VectorXd::Zero(needle_.dof_count()),
             last_.depth_mm, rows, gaps);
  return gaps.size() ? gaps.cwiseAbs().maxCoeff() : 0.0;
}

void NeedleActor::end_step(const TissueBackend& tissue) {
  for (PathNode& n : nodes_) n.current_mm = point_position(tissue, n.point, true);
  committed_u_ = [&tissue](int n) { return tissue.committed_displacement(n); };
  advance_mm_ = last_.advance_mm;
  time_s_ = last_.time_s;
  last_.tip_mm = needle_.tip_position();
  last_.rows = static_cast<int>(rows_.size());
  last_.max_residual_mm = shaft_offset_mm(tissue);
  last_.sum_abs_lambda_mN = lambda_.size() ? lambda_.cwiseAbs().sum() : 0.0;
  last_.max_abs_lambda_mN = lambda_.size() ? lambda_.cwiseAbs().maxCoeff() : 0.0;
  worst_residual_mm_ = std::max(worst_residual_mm_, last_.max_residual_mm);
  peak_sum_lambda_mN_ = std::max(peak_sum_lambda_mN_, last_.sum_abs_lambda_mN);
  last_.friction_mN = 0.0;
  for (const FrictionLoad& l : friction_) last_.friction_mN += l.force_mN;
  peak_friction_mN_ = std::max(peak_friction_mN_, last_.friction_mN);

  // The tip has cut far enough: a new path point where it stands, embedded in the tissue.
  const double cut_since = last_.depth_mm - nodes_.back().depth_mm;
  const bool finished = last_.advance_mm >= travel_mm_ - 1e-12;
  if (last_.depth_mm > 0.0 && (cut_since >= settings_.point_spacing_mm - 1e-9 || (finished && cut_since > 1e-6))) {
    PathNode n;
    n.point = embed(tissue, needle_.tip_position(), fmt::format("the needle tip at depth {:.2f} mm", last_.depth_mm));
    n.cut_mm = path_.tip_point();
    n.current_mm = point_position(tissue, n.point, true);
    n.tip_axis = needle_.tip_frame().col(0);
    n.depth_mm = last_.depth_mm;
    nodes_.push_back(n);
  }
  trajectory_.push_back(last_);
}

ActorValues NeedleActor::step_values() const {
  return {{"needle_depth_mm", last_.depth_mm},
          {"needle_tip_x_mm", last_.tip_mm.x()},
          {"needle_tip_y_mm", last_.tip_mm.y()},
          {"needle_tip_z_mm", last_.tip_mm.z()},
          {"needle_rows", static_cast<double>(last_.rows)},
          {"needle_max_residual_mm", last_.max_residual_mm},
          {"needle_sum_abs_lambda_mN", last_.sum_abs_lambda_mN},
          {"needle_friction_mN", last_.friction_mN}};
}

nlohmann::json NeedleActor::summary() const {
  nlohmann::json j;
  j["entry_point_mm"] = {entry_mm_.x(), entry_mm_.y(), entry_mm_.z()};
  j["gap_to_tissue_mm"] = gap_mm_;
  j["final_depth_mm"] = last_.depth_mm;
  j["final_tip_mm"] = {last_.tip_mm.x(), last_.tip_mm.y(), last_.tip_mm.z()};
  j["path_points"] = nodes_.size();
  j["worst_constraint_residual_mm"] = worst_residual_mm_;
  j["peak_sum_abs_lambda_mN"] = peak_sum_lambda_mN_;
  j["kappa_bevel_per_mm"] = settings_.kappa_bevel_per_mm;
  j["shaft_friction_mN_per_mm"] = settings_.shaft_friction_mN_per_mm;
  j["peak_friction_mN"] = peak_friction_mN_;
  j["diameter_mm"] = settings_.needle.diameter_mm;
  j["young_modulus_kpa"] = settings_.needle.young_modulus_kpa;
  return j;
}

}  // namespace prostasim::scenario
