// The needle actor coupled to a homogeneous block of tissue (quasi-static, linear): a 30 x 30 x
// 50 mm block, clamped on its sides and far face, the needle entering the free face z = 0 along
// +z at x = y = 0. Each test runs 40-odd steps of 1 mm on ~5,000 tetrahedra.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <iostream>

#include <Eigen/Dense>

#include "needle_stiff_medium.hpp"
#include "prostasim/meshing/box_mesh.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/scenario/condensed_tissue.hpp"
#include "prostasim/scenario/needle_actor.hpp"
#include "prostasim/scenario/scenario_config.hpp"
#include "prostasim/scenario/scenario_model.hpp"
#include "prostasim/scenario/scenario_runner.hpp"

#include "scenario_test_meshes.hpp"

namespace prostasim::scenario {
using namespace prostasim::scenario;
namespace {

constexpr double kPi = 3.14159265358979323846;
const double kThinMm = 0.4;
const double kBevelKappa = 0.01;

const ScenarioModel& block_model() {
  static const ScenarioModel model = prostasim::testing::clamped_needle_block(15.0, 50.0, 9, 12, "needle test block");
  return model;
}

// diameter 1 mm: the study's needle, which soft tissue yields to (it stays nearly straight);
// the bevel tests use a thin wire (0.4 mm, bending stiffness 1/39 of it) so the path shows.
NeedleActorSettings block_needle(double kappa, double depth_mm = 40.0, double diameter_mm = 1.0) {
  NeedleActorSettings s;
  s.needle.diameter_mm = diameter_mm;
  s.needle.length_mm = 60.0;
  s.needle.element_length_mm = 2.0;
  s.base_mm = {0.0, 0.0, -62.0};  // tip 2 mm short of the surface (in the guide)
  s.axis = {0.0, 0.0, 1.0};
  s.bevel_side = {1.0, 0.0, 0.0};
  s.kappa_bevel_per_mm = kappa;
  s.depth_mm = depth_mm;
  return s;
}

struct InsertionRun {
  std::vector<NeedleStepValues> steps;
  std::vector<StepRecord> records;
  double worst_residual_mm = 0.0;
  double max_shaft_offset_mm = 0.0;
  std::vector<Eigen::Vector3d> path;
  // With fields = true: the whole tissue displacement after every step (3 per node) and, at the
  // end, the sum over free nodes of the elastic force K u (= the external force on the tissue).
  std::vector<Eigen::VectorXd> fields;
  Eigen::Vector3d tissue_load_mN = Eigen::Vector3d::Zero();
  Eigen::Vector3d friction_on_tissue_mN = Eigen::Vector3d::Zero();
  Eigen::Vector3d friction_on_needle_mN = Eigen::Vector3d::Zero();
  Eigen::Vector3d rows_on_tissue_mN = Eigen::Vector3d::Zero();
};

InsertionRun insert(const NeedleActorSettings& settings, double time_step_s = 1.0, bool fields = false) {
  const ScenarioModel& model = block_model();
  auto body = model.make_body();
  CondensedTissueOptions o;
  o.time_step_s = time_step_s;
  o.lazy_responses = true;
  CondensedTissue tissue(*body, model.fixed_nodes, o);
  NeedleActor needle(settings, model.mesh);
  ScenarioRunner runner(tissue, {&needle});
  runner.initialize();
  InsertionRun run;
  const double end_s = (needle.gap_mm() + settings.depth_mm) / settings.speed_mm_s;
  const int steps = static_cast<int>(std::ceil(end_s / time_step_s - 1e-9));
  for (int k = 0; k < steps; ++k) {
    run.records.push_back(runner.step());
    run.worst_residual_mm = std::max(run.worst_residual_mm, needle.last().max_residual_mm);
    if (fields) run.fields.push_back(tissue.full_displacement());
    if (std::getenv("NEEDLE_DEBUG")) {
      const NeedleStepValues& v = needle.last();
      std::cout << "step " << k + 1 << " depth " << v.depth_mm << " tip " << v.tip_mm.transpose() << " rows "
                << v.rows << " res " << v.max_residual_mm << " sum|l| " << v.sum_abs_lambda_mN << " gs "
                << run.records.back().gauss_seidel.iterations << " " << run.records.back().gauss_seidel.residual
                << "\n";
    }
  }
  run.steps = needle.trajectory();
  run.max_shaft_offset_mm = needle.max_shaft_offset_mm();
  run.path = needle.path_points_mm();
  if (fields) {
    Eigen::VectorXd force;
    EXPECT_TRUE(body->internal_force(run.fields.back(), force));
    for (int n = 0; n < static_cast<int>(model.mesh.nodes.size()); ++n)
      if (!tissue.is_fixed(n)) run.tissue_load_mN += force.segment<3>(3 * n);
    run.friction_on_tissue_mN = needle.friction_force_on_tissue_mN();
    run.rows_on_tissue_mN = needle.row_force_on_tissue_mN();
    const Eigen::VectorXd& load = needle.needle_friction_load();
    for (int i = 0; i < load.size() / 6; ++i) run.friction_on_needle_mN += load.segment<3>(6 * i);
  }
  return run;
}

// Mean axial displacement (mm) of the free tissue nodes within radius_mm of the insertion axis
// (x = y = 0) between z_from and z_to.
double mean_axial_displacement(const Eigen::VectorXd& u, double radius_mm, double z_from, double z_to) {
  const meshing::TetMesh& mesh = block_model().mesh;
  double sum = 0.0;
  int count = 0;
  for (int n = 0; n < static_cast<int>(mesh.nodes.size()); ++n) {
    const Eigen::Vector3d& x = mesh.nodes[n];
    if (std::hypot(x.x(), x.y()) > radius_mm || x.z() < z_from || x.z() > z_to) continue;
    sum += u[3 * n + 2];
    ++count;
  }
  EXPECT_GT(count, 0);
  return count ? sum / count : 0.0;
}

// Least-squares x(s) = c0 + c1 s + c2 s^2 over samples with s in [from, to]; returns the
// coefficients and the rms residual.
Eigen::Vector3d quadratic_fit(const std::vector<double>& s, const std::vector<double>& x, double from, double to,
                              double* rms) {
  std::vector<int> use;
  for (std::size_t i = 0; i < s.size(); ++i)
    if (s[i] >= from - 1e-9 && s[i] <= to + 1e-9) use.push_back(static_cast<int>(i));
  Eigen::MatrixXd a(use.size(), 3);
  Eigen::VectorXd b(use.size());
  for (std::size_t k = 0; k < use.size(); ++k) {
    const double v = s[use[k]];
    a.row(k) << 1.0, v, v * v;
    b[k] = x[use[k]];
  }
  const Eigen::Vector3d c = a.colPivHouseholderQr().solve(b);
  *rms = std::sqrt((a * c - b).squaredNorm() / static_cast<double>(use.size()));
  return c;
}

TEST(NeedleActor, SymmetricTipGoesStraight) {
  const InsertionRun run = insert(block_needle(0.0));
  ASSERT_EQ(run.steps.back().depth_mm, 40.0);
  double lateral = 0.0, lambda = 0.0;
  for (const NeedleStepValues& v : run.steps) {
    lateral = std::max(lateral, std::hypot(v.tip_mm.x(), v.tip_mm.y()));
    lambda = std::max(lambda, v.sum_abs_lambda_mN);
  }
  EXPECT_LT(lateral, 1e-6);
  EXPECT_LT(lambda, 1e-6);
  EXPECT_NEAR(run.steps.back().tip_mm.z(), 40.0, 1e-3);  // axial motion free: the tip at the depth
  for (const StepRecord& r : run.records) EXPECT_TRUE(r.gauss_seidel.converged) << r.step;
}

TEST(NeedleActor, BevelTipCurvesTowardItsBevelSideWithNearConstantCurvature) {
  const double kappa = kBevelKappa;
  const InsertionRun run = insert(block_needle(kappa, 40.0, kThinMm));
  std::vector<double> depth, x;
  double off_plane = 0.0;
  for (const NeedleStepValues& v : run.steps) {
    if (v.depth_mm <= 0.0) continue;
    depth.push_back(v.depth_mm);
    x.push_back(v.tip_mm.x());
    off_plane = std::max(off_plane, std::abs(v.tip_mm.y()));
  }
  const double final_x = x.back();
  EXPECT_GT(final_x, 0.2) << "the tip moves toward +x, its bevel side";
  // The rigid-medium arc bounds it: the tissue yields, so the offset is smaller.
  const double rigid = (1.0 - std::cos(kappa * 40.0)) / kappa;
  EXPECT_LT(final_x, rigid);
  // Out of the bevel plane only by the mesh's anisotropy (the Kuhn split is not symmetric about
  // the plane y = 0).
  EXPECT_LT(off_plane, 0.05 * final_x) << "stays in the bevel plane";
  for (std::size_t i = 1; i < x.size(); ++i) EXPECT_GE(x[i], x[i - 1] - 0.01 * final_x) << depth[i];
  // Near-constant curvature: a parabola (a circle at these angles) fits the tip track.
  double rms = 0.0;
  const Eigen::Vector3d c = quadratic_fit(depth, x, 5.0, 40.0, &rms);
  EXPECT_GT(c[2], 0.0);
  EXPECT_GT(run.steps.back().sum_abs_lambda_mN, 1.0) << "the tissue holds the needle on its path";
  EXPECT_LT(rms, 0.02 * final_x) << "curvature 2*c2 = " << 2 * c[2] << " /mm";
  // Curvature of the first and second half agree within 25%.
  double rms1 = 0.0, rms2 = 0.0;
  const double k1 = 2.0 * quadratic_fit(depth, x, 5.0, 22.0, &rms1)[2];
  const double k2 = 2.0 * quadratic_fit(depth, x, 22.0, 40.0, &rms2)[2];
  EXPECT_NEAR(k1, k2, 0.25 * std::max(k1, k2)) << "k1 " << k1 << " k2 " << k2;
  std::cout << "[bevel] final tip offset " << final_x << " mm (rigid medium " << rigid << " mm), fitted curvature "
            << 2 * c[2] << " /mm (kappa " << kappa << "), halves " << k1 << " / " << k2 << ", fit rms " << rms
            << " mm, worst shaft residual " << run.worst_residual_mm << " mm\n";
}

TEST(NeedleActor, HalfTurnMidwayReversesTheCurvature) {
  const double kappa = kBevelKappa;
  NeedleActorSettings s = block_needle(kappa, 40.0, kThinMm);
  s.rotation = needle::RotationSchedule(needle::RotationSchedule::Key::depth_mm, {{0, 0}, {20, 0}, {20, 180}});
  const InsertionRun run = insert(s);
  std::vector<double> depth, x;
  for (const NeedleStepValues& v : run.steps)
    if (v.depth_mm > 0.0) {
      depth.push_back(v.depth_mm);
      x.push_back(v.tip_mm.x());
    }
  double rms1 = 0.0, rms2 = 0.0;
  const double k1 = 2.0 * quadratic_fit(depth, x, 4.0, 20.0, &rms1)[2];
  const double k2 = 2.0 * quadratic_fit(depth, x, 24.0, 40.0, &rms2)[2];
  EXPECT_GT(k1, 0.0);
  EXPECT_LT(k2, 0.0);
  std::cout << "[half turn] curvature before " << k1 << " /mm, after " << k2 << " /mm, final x " << x.back()
            << " mm, worst shaft residual " << run.worst_residual_mm << " mm\n";
}

TEST(NeedleActor, BevelDeflectionDoesNotDependOnTheTimeStep) {
  // 1 s steps cut 1 mm, twice the path point spacing; 0.25 s steps cut a quarter of it. The
  // bevel's turn per path interval is capped at the spacing, so both give the same path (before
  // the cap the 1 s deflection was twice the small-step one).
  auto final_tip = [](double dt) {
    const InsertionRun run = insert(block_needle(kBevelKappa, 20.0, kThinMm), dt);
    EXPECT_NEAR(run.steps.back().depth_mm, 20.0, 1e-9);
    return run.steps.back().tip_mm;
  };
  const Eigen::Vector3d coarse = final_tip(1.0), fine = final_tip(0.25);
  EXPECT_GT(fine.x(), 0.05);
  EXPECT_NEAR(coarse.x(), fine.x(), 0.1 * fine.x());  // measured 5.5 %; without the cap 1 s gave ~2x
  EXPECT_LT((coarse - fine).norm(), 0.01);
  std::cout << "[step size] tip at 20 mm: 1 s " << coarse.transpose() << ", 0.25 s " << fine.transpose()
            << ", difference " << (coarse - fine).norm() << " mm\n";
}

TEST(NeedleActor, ShaftStaysOnTheCutPath) {
  // Stated tolerance: 1e-3 mm normal offset of every needle node inside from the embedded path,
  // at the end of every step (the rows are linearised; the corotational beam and the moving
  // tissue leave second-order offsets, corrected in the next step).
  const InsertionRun run = insert(block_needle(kBevelKappa, 40.0, kThinMm));
  EXPECT_LT(run.worst_residual_mm, 1e-3);
  EXPECT_LT(run.max_shaft_offset_mm, 1e-3);
  for (const StepRecord& r : run.records) {
    EXPECT_TRUE(r.gauss_seidel.converged) << r.step << ": " << r.gauss_seidel.message;
    ASSERT_EQ(r.actor_values.size(), 1u);
    bool named = false;
    for (const auto& [name, value] : r.actor_values[0]) named |= name == "needle_max_residual_mm";
    EXPECT_TRUE(named);
  }
  EXPECT_EQ(run.path.size(), 41u);  // 1 mm steps > 0.5 mm spacing: a point per step
  std::cout << "[shaft] worst offset " << run.worst_residual_mm << " mm over " << run.steps.size() - 1
            << " steps, path points " << run.path.size() << ", rows at the end " << run.steps.back().rows << "\n";
}

TEST(NeedleActor, WithoutShaftFrictionAStraightInsertionLeavesTheTissueAtRest) {
  // Free sliding (the default, 0 mN/mm): a symmetric tip cuts straight, nothing pushes the
  // tissue, so it does not move at all; no friction is reported.
  const InsertionRun run = insert(block_needle(0.0, 20.0), 1.0, true);
  double friction = 0.0;
  for (const NeedleStepValues& v : run.steps) friction = std::max(friction, v.friction_mN);
  EXPECT_EQ(friction, 0.0);
  EXPECT_EQ(run.friction_on_tissue_mN.norm(), 0.0);
  EXPECT_LT(run.fields.back().cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT(run.tissue_load_mN.norm(), 1e-6);
}

TEST(NeedleActor, ShaftFrictionForceBalance) {
  // The tissue's elastic response K u, summed over its free nodes, is the external force it
  // felt: it must equal the friction loads plus the rows' forces (the runner applied the loads
  // consistently), the friction must total f x depth along the path, and the needle must feel
  // the opposite. The straight path tilts by microradians (the Kuhn split is not symmetric, so
  // the axial drag moves the path points sideways by ~5 um), hence the axial tolerances.
  const double f = 0.5;  // mN/mm
  NeedleActorSettings s = block_needle(0.0, 30.0);
  s.shaft_friction_mN_per_mm = f;
  const InsertionRun run = insert(s, 1.0, true);
  const double expected = f * 30.0;
  const Eigen::Vector3d applied = run.friction_on_tissue_mN + run.rows_on_tissue_mN;
  EXPECT_LT((run.tissue_load_mN - applied).norm(), 1e-9 * expected)
      << run.tissue_load_mN.transpose() << " vs " << applied.transpose();
  EXPECT_NEAR(run.steps.back().friction_mN, expected, 1e-12 * expected);
  EXPECT_NEAR(run.friction_on_tissue_mN.z(), expected, 1e-6 * expected);
  EXPECT_NEAR(run.tissue_load_mN.z(), expected, 1e-5 * expected);
  EXPECT_LT(run.rows_on_tissue_mN.z(), 1e-5 * expected) << "rows push normal to the path";
  EXPECT_LT((run.friction_on_needle_mN + run.friction_on_tissue_mN).norm(), 1e-12 * expected)
      << "the needle feels the opposite force";
  // Every step reports f x depth, held after the base stops.
  for (const NeedleStepValues& v : run.steps) EXPECT_NEAR(v.friction_mN, f * v.depth_mm, 1e-12 * expected);
  for (const StepRecord& r : run.records) EXPECT_TRUE(r.gauss_seidel.converged) << r.step;
  EXPECT_LT(run.worst_residual_mm, 1e-3) << "the shaft stays on the path";
  std::cout << "[friction balance] f " << f << " mN/mm, depth 30 mm: sum K u " << run.tissue_load_mN.transpose()
            << " mN, friction + rows " << applied.transpose() << " mN (f x depth " << expected
            << "), tip off axis " << std::hypot(run.steps.back().tip_mm.x(), run.steps.back().tip_mm.y())
            << " mm, worst shaft residual " << run.worst_residual_mm << " mm\n";
}

TEST(NeedleActor, ShaftFrictionDragsTheTissueAlongTheInsertion) {
  NeedleActorSettings s = block_needle(0.0, 40.0);
  s.shaft_friction_mN_per_mm = 0.5;
  const InsertionRun run = insert(s, 1.0, true);
  // The nodes along the path move in the insertion direction (+z), more as the needle goes
  // deeper (the drag grows with the inserted length), and more than the block on average.
  double previous = 0.0;
  for (double depth : {10.0, 20.0, 30.0, 40.0}) {
    int k = -1;
    for (std::size_t i = 0; i < run.steps.size(); ++i)
      if (std::abs(run.steps[i].depth_mm - depth) < 1e-9) k = static_cast<int>(i) - 1;  // steps[0] = start
    ASSERT_GE(k, 0) << depth;
    const double near = mean_axial_displacement(run.fields[k], 3.0, 0.0, 40.0);
    const double all = mean_axial_displacement(run.fields[k], 100.0, 0.0, 50.0);
    EXPECT_GT(near, 0.0) << depth;
    EXPECT_GT(near, 1.1 * previous) << depth;
    EXPECT_GT(near, 2.0 * all) << depth;
    std::cout << "[friction drag] depth " << depth << " mm: mean u_z near the path " << near << " mm, all nodes "
              << all << " mm\n";
    previous = near;
  }
}

TEST(NeedleActor, ShaftFrictionResponseIsLinearInTheFriction) {
  // Quasi-static linear tissue: the friction-induced displacement is proportional to f (to the
  // second-order shift of the embedded points with the dragged tissue, small at this f).
  const double f = 1e-4;
  auto final_field = [](double friction) {
    NeedleActorSettings s = block_needle(0.0, 20.0);
    s.shaft_friction_mN_per_mm = friction;
    return insert(s, 1.0, true).fields.back();
  };
  const Eigen::VectorXd u0 = final_field(0.0), u1 = final_field(f), u2 = final_field(2.0 * f);
  const Eigen::VectorXd d1 = u1 - u0, d2 = u2 - u0;
  ASSERT_GT(d1.norm(), 0.0);
  const double error = (d2 - 2.0 * d1).norm() / (2.0 * d1.norm());
  EXPECT_LT(error, 1e-6) << "relative departure from linearity";
  std::cout << "[friction linear] f " << f << " mN/mm: |du(2f) - 2 du(f)| / |2 du(f)| = " << error
            << ", max |du(f)| " << d1.cwiseAbs().maxCoeff() << " mm\n";
}

TEST(NeedleActor, BadInput) {
  const meshing::TetMesh& mesh = block_model().mesh;
  for (double d : {0.0, -1.0}) {
    NeedleActorSettings s = block_needle(0.0);
    s.needle.diameter_mm = d;
    EXPECT_THROW(NeedleActor(s, mesh), pipeline::InputError) << d;
  }
  {
    NeedleActorSettings s = block_needle(0.0);
    s.base_mm = {0.0, 0.0, -55.0};  // tip 5 mm inside the tissue
    try {
      NeedleActor a(s, mesh);
      ADD_FAILURE() << "a tip inside the tissue was accepted";
    } catch (const pipeline::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("inside the tissue"), std::string::npos) << e.what();
    }
  }
  {
    NeedleActorSettings s = block_needle(0.0);
    s.base_mm = {40.0, 0.0, -62.0};  // beside the block: the axis misses it
    EXPECT_THROW(NeedleActor(s, mesh), pipeline::InputError);
  }
  {
    NeedleActorSettings s = block_needle(0.0, 55.0);  // the block is 50 mm deep
    s.needle.length_mm = 70.0;
    s.base_mm = {0.0, 0.0, -72.0};
    try {
      NeedleActor a(s, mesh);
      ADD_FAILURE() << "an insertion beyond the mesh was accepted";
    } catch (const pipeline::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("leaves the mesh"), std::string::npos) << e.what();
    }
  }
  {
    NeedleActorSettings s = block_needle(0.0);
    s.speed_mm_s = 0.0;
    EXPECT_THROW(NeedleActor(s, mesh), pipeline::InputError);
  }
  {
    NeedleActorSettings s = block_needle(0.0);
    s.shaft_friction_mN_per_mm = -0.1;
    try {
      NeedleActor a(s, mesh);
      ADD_FAILURE() << "a negative shaft friction was accepted";
    } catch (const pipeline::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("shaft_friction_mN_per_mm"), std::string::npos) << e.what();
    }
  }
  {
    // The scenario file's key: read when >= 0, an InputError naming it when negative.
    nlohmann::json j = {{"needle", {{"shaft_friction_mN_per_mm", 0.25}}}};
    EXPECT_EQ(scenario_settings_from_json(j, "test.json").needle.shaft_friction_mN_per_mm, 0.25);
    EXPECT_EQ(to_json(scenario_settings_from_json(j, "test.json"))["needle"]["shaft_friction_mN_per_mm"], 0.25);
    j["needle"]["shaft_friction_mN_per_mm"] = -1.0;
    try {
      scenario_settings_from_json(j, "test.json");
      ADD_FAILURE() << "a negative needle.shaft_friction_mN_per_mm was accepted";
    } catch (const pipeline::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("shaft_friction_mN_per_mm"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace prostasim::scenario
