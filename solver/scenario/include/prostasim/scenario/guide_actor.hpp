#pragma once
// The needle guide as a scenario actor: a rigid, prescribed body (no compliance of its own)
// in frictionless (or Coulomb) unilateral contact with tissue surface points.
//
// Contact row per candidate point p near the guide: gap g = phi(x_p) >= 0 with phi the guide's
// signed distance at its position at t_next, linearised at x_lin, the tissue's
// linearisation_displacement (the start-of-step position; in a nonlinear body's further
// constraint rounds, the previous round's equilibrium):
//   g_free = phi(x_lin) + n . (u_free - u_lin),   direction n = grad phi (out of the guide),
// so lambda >= 0 pushes the tissue out of the guide (compressive only). Coulomb friction adds two
// tangent rows per contact on the slip increment (from the start of the step) relative to the guide.
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "prostasim/contact/contact_surface.hpp"
#include "prostasim/contact/guide.hpp"
#include "prostasim/scenario/scenario_actor.hpp"
#include "prostasim/scenario/scenario_model.hpp"

namespace prostasim::scenario {

struct GuideContactOptions {
  // Rows for points whose free gap is below this (mm); farther points cannot touch in one step.
  double activation_margin_mm = 0.5;
  // Points that come no closer than this to the guide anywhere along its trajectory are
  // dropped up front (mm).
  double reach_margin_mm = 3.0;
  double friction_coefficient = 0.0;  // Coulomb mu; 0 = frictionless
  // A guide that starts deeper than this inside the tissue is an input error (mm).
  double start_penetration_tolerance_mm = 0.05;
};

// Where the guide's pose comes from (guide_pose.hpp): the rectal lumen and the prostate of the
// model ("anatomy"), the scenario's axis_point_mm / axis_direction / travel_direction
// ("scenario"), or a 3D Slicer markups file's entry point and direction ("markups").
enum class GuidePoseSource { anatomy, scenario, markups };
const char* to_string(GuidePoseSource source);
// InputError naming `where` for an unknown name.
GuidePoseSource guide_pose_source_from_string(const std::string& text, const std::string& where);

// The "guide" section of a scenario file (scenario_config.hpp reads it).
struct GuideSettings {
  bool enabled = true;
  // In code the pose is the one below (the default phantom's); a scenario file that gives no
  // axis_point_mm, axis_direction or travel_direction (the bundled ones) gets "anatomy".
  GuidePoseSource pose = GuidePoseSource::scenario;
  std::string markups_file;  // pose "markups": a .mrk.json with a Line (entry -> direction)
  double radius_mm = 7.0;
  double length_mm = 60.0;
  // The guide's axis passes through axis_point_mm along axis_direction (base toward tip); the tip
  // apex sits tip_along_axis_mm beyond the point. Defaults: the default phantom's rectal axis.
  Eigen::Vector3d axis_point_mm{0.0, -23.0, -12.0};
  Eigen::Vector3d axis_direction{0.0, 0.0, 1.0};
  double tip_along_axis_mm = 12.0;
  // "touch": advance from that pose along the travel direction until the nearest lumen point is
  // initial_gap_mm away (against the anterior wall); "as_given": use the pose as it is.
  std::string placement = "touch";
  double initial_gap_mm = 0.0;
  Eigen::Vector3d travel_direction{0.0, 1.0, 0.0};  // toward the prostate (anterior, +y in RAS)
  // Ramp distance_mm at speed_mm_s from start_time_s, then held; or a (time_s, displacement_mm)
  // CSV file (relative paths: to the scenario file's folder).
  double distance_mm = 5.0;
  double speed_mm_s = 0.5;
  double start_time_s = 0.0;
  std::string trajectory_file;
  std::string contact_node_set = "rectal_lumen";
  int surface_subdivision = 2;
  // The contact points' reference positions: on a curved interpolation through the lumen's nodes
  // or on its flat facets (contact_surface.hpp). Curved by default: the facets' sag differs from
  // one mesh of a segmentation to the next (refined meshes' final force scatter 5.8 % on facets,
  // 1.7 % curved).
  contact::SurfaceShape surface_shape = contact::SurfaceShape::curved;
  GuideContactOptions contact;
  double max_placement_shift_mm = 40.0;
  // Set by resolve_scenario_pose: the fields above are the model's resolved pose, and the
  // report of how it was found (written to summary.json as guide.pose).
  bool pose_resolved = false;
  nlohmann::json pose_report;
  // A rectal axis known from elsewhere (prostasim-phantom's phantom.json): never the pose, only
  // compared with it in the report.
  std::optional<Eigen::Vector3d> reference_axis_point_mm, reference_axis_direction;
  std::string reference_source;
};

// The least signed distance of the points to the guide translated by offset_mm; `which` gets
// the index of the nearest point.
double nearest_point_distance_mm(const contact::GuideGeometry& guide, const Eigen::Vector3d& offset_mm,
                                 const std::vector<contact::SurfacePoint>& points, int* which = nullptr);

// How far to advance the guide from its given pose along `travel` until the nearest point is
// gap_mm away (the guide placed against the wall). InputError when the given pose already
// penetrates the tissue by more than tolerance_mm, or nothing is met within max_shift_mm.
double touch_shift_mm(const contact::GuideGeometry& guide, const Eigen::Vector3d& travel,
                      const std::vector<contact::SurfacePoint>& points, double gap_mm, double max_shift_mm,
                      double tolerance_mm);

class GuideActor : public ScenarioActor {
 public:
  // travel_direction: unit direction of the prescribed displacement (toward the prostate).
  // candidates: tissue surface points that may touch the guide (e.g. the rectal lumen).
  GuideActor(contact::GuideGeometry geometry, const Eigen::Vector3d& travel_direction, contact::GuideTrajectory trajectory,
             std::vector<contact::SurfacePoint> candidates, GuideContactOptions options = {});

  std::string name() const override { return "guide"; }
  std::vector<int> constraint_nodes() const override;
  void initialize(const TissueBackend& tissue) override;
  void begin_step(double time_next_s) override;
  void add_constraints(const TissueBackend& tissue, ConstraintAssembly& rows) override;
  void apply_multipliers(const TissueBackend& tissue, const Eigen::VectorXd& lambda) override;
  void end_step(const TissueBackend& tissue) override;
  // guide_depth_mm, contact_force_mN, contact_force_along_travel_mN, active_contacts,
  // max_penetration_mm
  ActorValues step_values() const override;
  nlohmann::json summary() const override;

  const contact::GuideGeometry& geometry() const { return geometry_; }
  const std::vector<contact::SurfacePoint>& candidates() const { return candidates_; }
  double depth_mm() const { return depth_mm_; }
  Eigen::Vector3d offset_mm() const { return depth_mm_ * travel_; }
  // Total force on the tissue (mN) and the multipliers of the last step (one per candidate).
  const Eigen::Vector3d& contact_force_mN() const { return force_; }
  const std::vector<double>& normal_multipliers() const { return lambda_normal_; }
  int active_contacts() const { return active_; }
  double max_penetration_mm() const { return max_penetration_mm_; }
  double min_multiplier_mN() const { return min_lambda_; }

 private:
  // Which of the tissue's displacements a surface point is interpolated from.
  enum class State { committed, current, linearisation };
  Eigen::Vector3d point_displacement(const TissueBackend& tissue, const contact::SurfacePoint& p, State state) const;

  contact::GuideGeometry geometry_;
  Eigen::Vector3d travel_;
  contact::GuideTrajectory trajectory_;
  std::vector<contact::SurfacePoint> candidates_;
  GuideContactOptions options_;
  double depth_mm_ = 0.0;
  double previous_depth_mm_ = 0.0;
  // Per candidate: the last multipliers (normal, two tangents) for warm starts.
  std::vector<double> lambda_normal_;
  std::vector<Eigen::Vector2d> lambda_tangent_;
  // Rows of this step: candidate index and its normal and tangent directions.
  struct ActiveRow {
    int candidate;
    int first_row;  // local to this actor's rows
    Eigen::Vector3d normal, t1, t2;
  };
  std::vector<ActiveRow> rows_;
  Eigen::Vector3d force_ = Eigen::Vector3d::Zero();
  int active_ = 0;
  double max_penetration_mm_ = 0.0;
  double worst_penetration_mm_ = 0.0;
  double min_lambda_ = 0.0;
  double peak_force_mN_ = 0.0;
};

struct GuidePlacement {
  contact::GuideGeometry geometry;      // after placement
  double shift_mm = 0.0;       // advance along the travel direction applied by "touch"
  std::vector<contact::SurfacePoint> surface;  // all contact surface points of the node set
  Eigen::Vector3d travel_direction = Eigen::Vector3d::UnitY();  // unit, of the resolved pose
  nlohmann::json pose;  // the resolved pose's report (guide_pose.hpp)
};
// The guide of the settings placed on the model: its geometry at the pose the settings give
// (resolved first when not yet: guide_pose.hpp), advanced until it touches the contact surface
// (placement "touch"). InputError naming the pose used and the settings that change it: a guide
// that starts inside tissue (a surface point in it, or its tip inside a tetrahedron), an empty
// contact node set, no contact within reach.
GuidePlacement place_guide(const ScenarioModel& model, const GuideSettings& settings);

}  // namespace prostasim::scenario
