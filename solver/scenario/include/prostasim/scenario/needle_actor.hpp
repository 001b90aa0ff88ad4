#pragma once
// The needle as a scenario actor (Duriez et al. 2009): the corotational beam needle of
// needle_beam.hpp, driven at its base along the guide axis and turned by a rotation schedule,
// coupled to the tissue by bilateral constraints on the path its tip cuts.
//
// The path. The bevel turns the cut (Webster et al. 2006): from the last path point (the
// anchor, cut with the needle's tip axis t there) the tip cuts along the chord of an arc of
// curvature kappa_bevel toward the needle's current bevel side b: after a cut length l the chord
// direction is cos(kappa l / 2) t + sin(kappa l / 2) b. The cutting direction thus follows the
// needle's own tip, so in a rigid medium the path is Webster's circle and in soft tissue the
// tissue and the needle share the deflection. The path is a polyline of points embedded in the
// tetrahedra that contained them when they were cut (barycentric, so they move with the
// tissue); a new point is embedded at the needle tip once it is point_spacing_mm beyond the last.
// CutPath (the kinematic rigid-medium path) gives the depth and, at construction, the path the
// checks and the declared tissue nodes use.
//
// Rows (all bilateral, lambda = force on the tissue along the tissue term, mN):
//   tip:     n . (x_tip - x_anchor) = 0 for the two normals n of the chord from the last path
//            point (the anchor) to the cut tip: the tip on the line it cuts; axial motion free;
//   sliding: n . (x_i - x_a) = 0 for every shaft node i inside the tissue, with a the start of
//            the path segment it projects onto and n the segment's two normals: on the path,
//            free along it (no shaft friction).
// Tissue term: the point's tetrahedron, direction -n; the needle's rows +n, its block
// H_n A_n^-1 H_n^T. The rows alone are solved directly (LU; the spin-based beam tangent is not
// symmetric) and passed as the warm start, so the runner's Gauss-Seidel confirms the solution in
// one sweep when the needle is the only actor and starts near it otherwise.
//
// Shaft friction (optional, Okamura et al. 2004): the shaft inside the tissue drags it with a
// force per inserted length f = shaft_friction_mN_per_mm, total f * depth, lumped to the embedded
// path points by the cut length each represents (half of each neighbouring interval; the last
// point also carries the cut beyond it to the tip), along the local path tangent in the insertion
// direction on the tissue and opposite on the needle (at the needle's material point there). They
// are known loads (ConstraintAssembly::add_load), not rows: the runner adds the tissue's response
// to them to the rows' free values and applies them in the tissue's correction; the needle's free
// motion includes its share. When the base stops the force is held (stick: static friction keeps
// the tissue dragged; relaxation is a separate, viscoelastic effect). See docs/needle_friction.md.
//
// The needle is quasi-static (no mass): each step is one linearised (Newton) step of the beam
// from its current state, the leftover imbalance carried to the next step; lambda is the total
// force of the step in every tissue mode.
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "prostasim/contact/marker_embedding.hpp"
#include "prostasim/needle/needle_beam.hpp"
#include "prostasim/needle/needle_path.hpp"
#include "prostasim/scenario/scenario_actor.hpp"

namespace prostasim::scenario {

struct NeedleActorSettings {
  prostasim::needle::NeedleParameters needle;
  // The base (clamp) at t = 0 and the insertion axis (base toward tip); the needle lies straight
  // along it, its tip at base + length * axis, at or short of the tissue surface (in the guide).
  Eigen::Vector3d base_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d bevel_side = Eigen::Vector3d::UnitX();  // at needle angle 0
  double kappa_bevel_per_mm = 0.0;
  prostasim::needle::RotationSchedule rotation;
  double speed_mm_s = 1.0;
  double start_time_s = 0.0;   // the base starts moving then
  double depth_mm = 60.0;      // insertion depth into the tissue (beyond the entry point)
  double point_spacing_mm = 0.5;
  // The tip may start this far inside the tissue and still count as "at the surface" (mm).
  double surface_tolerance_mm = 0.05;
  // How far along the axis beyond the tip the tissue surface is searched for (mm); the needle
  // must reach the tissue with its length.
  double locate_tolerance_mm = 1e-3;
  // Tissue nodes within this distance of the rigid-medium path are declared to the tissue (their
  // responses prefetched; the condensed modes know only these): the path may deviate this far.
  double tube_radius_mm = 4.0;
  // Sliding rows at needle nodes at least this far apart along the needle (from the tip back):
  // rows denser than the tissue elements lock (two points of one tetrahedron cannot follow a
  // kink of the stiff wire), giving large opposing multipliers.
  double sliding_spacing_mm = 6.0;
  // When the needle rides on a moving carrier (the guide pushed along the needle axis): the
  // carrier's displacement along the axis at time t (mm), added to the base travel; the depth
  // counts the insertion only (the tissue at the entry moves with the carrier).
  std::function<double(double)> carrier_advance_mm;
  // Friction along the shaft inside the tissue, force per inserted length (mN/mm, >= 0; 0 = free
  // sliding). See the header comment.
  double shaft_friction_mN_per_mm = 0.0;
};

struct NeedleStepValues {
  double time_s = 0.0;
  double advance_mm = 0.0;   // base travel since the start
  double depth_mm = 0.0;     // length of the cut path
  Eigen::Vector3d tip_mm = Eigen::Vector3d::Zero();
  int rows = 0;
  double max_residual_mm = 0.0;  // largest normal offset of a constrained node after the step
  double sum_abs_lambda_mN = 0.0;
  double max_abs_lambda_mN = 0.0;
  double friction_mN = 0.0;  // total shaft friction applied this step (f * depth)
};

class NeedleActor : public ScenarioActor {
 public:
  // InputError on bad parameters (diameter, modulus, ...), speed or depth <= 0, a tip that
  // starts inside the tissue, an axis that misses it, or a rigid-medium path that leaves the
  // mesh before the depth (the mesh in its reference configuration; the actor keeps a pointer).
  NeedleActor(NeedleActorSettings settings, const meshing::TetMesh& mesh);

  std::string name() const override { return "needle"; }
  // Nodes of the tetrahedra the rigid-medium path crosses (prefetched by the tissue).
  std::vector<int> constraint_nodes() const override { return predicted_nodes_; }
  // Embeds the entry point.
  void initialize(const TissueBackend& tissue) override;
  void begin_step(double time_next_s) override;
  void add_constraints(const TissueBackend& tissue, ConstraintAssembly& rows) override;
  void apply_multipliers(const TissueBackend& tissue, const Eigen::VectorXd& lambda) override;
  void end_step(const TissueBackend& tissue) override;
  // needle_depth_mm, needle_tip_x_mm, _y_mm, _z_mm, needle_rows, needle_max_residual_mm,
  // needle_sum_abs_lambda_mN, needle_friction_mN
  ActorValues step_values() const override;
  nlohmann::json summary() const override;

  const prostasim::needle::NeedleBeam& needle() const { return needle_; }
  const prostasim::needle::CutPath& cut_path() const { return path_; }
  const Eigen::Vector3d& entry_point_mm() const { return entry_mm_; }
  double gap_mm() const { return gap_mm_; }
  const std::vector<NeedleStepValues>& trajectory() const { return trajectory_; }
  const NeedleStepValues& last() const { return last_; }
  // Current positions of the embedded path points (tissue displacement at the end of the step).
  std::vector<Eigen::Vector3d> path_points_mm() const;
  // The largest normal distance of a constrained needle node to the path after the last step (mm).
  double max_shaft_offset_mm() const { return last_.max_residual_mm; }
  // This step's shaft friction: the sum of the forces on the tissue (mN) and the needle's nodal
  // load (6N, the opposite forces).
  Eigen::Vector3d friction_force_on_tissue_mN() const;
  const Eigen::VectorXd& needle_friction_load() const { return needle_friction_load_; }
  // This step's row forces on the tissue, summed: sum_r lambda_r (-n_r) (mN).
  Eigen::Vector3d row_force_on_tissue_mN() const;

 private:
  struct PathNode {
    contact::EmbeddedPoint point;       // tet, nodes, weights; embedded_position_mm = reference position
    Eigen::Vector3d cut_mm;    // the same point in CutPath's coordinates
    Eigen::Vector3d current_mm;  // position after the last committed step
    Eigen::Vector3d tip_axis;    // the needle's tip axis when the point was cut
    double depth_mm = 0.0;       // cut length when the point was cut
  };
  struct Row {
    int needle_node;
    int path_node;        // start of the path segment (the anchor for the tip)
    contact::EmbeddedPoint point;  // the tissue term's material point
    Eigen::Vector3d normal;
  };
  struct FrictionLoad {
    contact::EmbeddedPoint point;        // a path point's material point
    Eigen::Vector3d direction;  // path tangent, insertion direction (force on the tissue)
    double force_mN = 0.0;
  };
  using NodeDisplacement = std::function<Eigen::Vector3d(int)>;
  // The shaft friction loads at cut depth depth_mm from the start-of-step path (sets friction_
  // and needle_friction_load_).
  void compute_friction(double depth_mm);
  Eigen::Vector3d reference_of(const contact::EmbeddedPoint& p) const;
  double shaft_offset_mm(const TissueBackend& tissue) const;
  double advance_at(double time_s) const;
  double depth_at_advance(double advance_mm) const;
  double schedule_key(double advance_mm, double time_s) const;
  Eigen::Vector3d point_position(const TissueBackend& tissue, const contact::EmbeddedPoint& p, bool committed) const;
  contact::EmbeddedPoint embed(const TissueBackend& tissue, const Eigen::Vector3d& x, const std::string& what) const;
  Eigen::Vector3d tip_line_direction() const;
  // Rows from path-node positions and predicted needle positions; gaps n . (x_i - p_a).
  // Rows from the start-of-step path and predicted needle positions (current + dq); gaps
  // n . (x_i - p) with the tissue points p displaced by u.
  void build_rows(const NodeDisplacement& u, const Eigen::VectorXd& dq, double depth_mm, std::vector<Row>& rows,
                  Eigen::VectorXd& gaps) const;

  NeedleActorSettings settings_;
  prostasim::needle::NeedleBeam needle_;
  prostasim::needle::CutPath path_;
  const meshing::TetMesh* mesh_;
  contact::TetLocator locator_;
  std::vector<int> predicted_nodes_;
  std::vector<char> declared_;  // per mesh node
  Eigen::Vector3d entry_mm_ = Eigen::Vector3d::Zero();
  double gap_mm_ = 0.0;
  double travel_mm_ = 0.0;  // gap + depth
  double advance_mm_ = 0.0;
  double time_s_ = 0.0;
  std::vector<PathNode> nodes_;
  // This step
  Eigen::VectorXd dq_free_;
  NodeDisplacement committed_u_;  // the tissue at the start of the step (set at end_step)
  Eigen::MatrixXd needle_compliance_;  // A_n^-1 H_n^T
  std::vector<Row> rows_;
  Eigen::VectorXd lambda_;
  NeedleStepValues last_;
  std::vector<NeedleStepValues> trajectory_;
  double worst_residual_mm_ = 0.0;
  double peak_sum_lambda_mN_ = 0.0;
  std::vector<FrictionLoad> friction_;
  Eigen::VectorXd needle_friction_load_;  // 6N
  double peak_friction_mN_ = 0.0;
};

// The straight needle of settings: base, axis, length (for the start pose in the guide).
prostasim::needle::NeedleBeam make_needle_beam(const NeedleActorSettings& settings);

}  // namespace prostasim::scenario
