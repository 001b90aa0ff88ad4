// The insertion side of the discrepancy workflow on a homogeneous block with a needle (the block of
// needle_actor_test.cpp, 30 x 30 x 50 mm, ~5,000 tetrahedra, a thin 0.4 mm bevel-tip wire entering
// the free face along +z, 30 mm deep in 1 s steps): the forward model reproduces run_simulation
// at the null values, reuses its condensed tissue for needle-only changes (reset, no new
// factorisation) with identical results, tip.csv round trips and refuses bad files, and a
// diagnosis on ultrasound-noisy tips names a hidden bevel curvature (fitted within 20%, RMSE at
// noise) and adds nothing to noise-only data.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "prostasim/diagnosis/insertion_forward.hpp"
#include "prostasim/diagnosis/insertion_measurements.hpp"
#include "prostasim/meshing/box_mesh.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/scenario/scenario_simulation.hpp"

#include "scenario_test_meshes.hpp"

using namespace prostasim;
using namespace prostasim::contact;
using namespace prostasim::scenario;
using namespace prostasim::diagnosis;
namespace fs = std::filesystem;

namespace {

const ScenarioModel& block() {
  static const ScenarioModel model = prostasim::testing::clamped_needle_block(15.0, 50.0, 9, 12, "insertion diagnosis block");
  return model;
}

ScenarioSettings block_insertion(double kappa = 0.01) {
  ScenarioSettings s;
  s.name = "block insertion";
  s.time_step_s = 1.0;
  s.mode = SimulationMode::quasi_static;
  s.vtu_every = 0;
  s.guide.enabled = false;
  s.gauss_seidel = {1000, 1e-6, 1.0};
  NeedleScenarioSettings& n = s.needle;
  n.enabled = true;
  n.diameter_mm = 0.4;
  n.length_mm = 60.0;
  n.element_length_mm = 2.0;
  n.kappa_bevel_per_mm = kappa;
  n.axis = Eigen::Vector3d(0.0, 0.0, 1.0);
  n.tip_start_mm = Eigen::Vector3d(0.0, 0.0, -1.0);
  n.bevel_side = {1.0, 0.0, 0.0};
  n.depth_mm = 30.0;
  n.tube_radius_mm = 4.0;
  return s;
}

std::vector<MarkerDefinition> block_markers() { return {{1, {3.0, 0.0, 15.0}}, {2, {-3.0, 2.0, 25.0}}}; }

// The needle candidates. The block's one stiffness is left out: in a homogeneous block a stiffer
// tissue bends the yielding wire along its bevel arc much as a stronger bevel does (the two tip
// signatures are nearly parallel), so only a multi-organ path (the phantom, diagnose_insertion.sh)
// tells them apart.
std::vector<EffectSpec> block_candidates(const InsertionForward& f) {
  std::vector<EffectSpec> c;
  for (const auto& s : f.candidates())
    if (s.name == effect_names::bevel_curvature || s.name == effect_names::shaft_friction) c.push_back(s);
  return c;
}

InstrumentNoise ultrasound() {
  InstrumentNoise n;
  n.tip_sigma_mm = 0.05;  // a precise tracker: the block's wire yields, its bevel signal is small
  n.tip_interval_s = 0.5;
  n.marker_sigma_mm = 0.08;
  n.marker_interval_s = 0.5;
  return n;
}

}  // namespace

TEST(InsertionDiagnosis, NullValuesReproduceRunSimulationAndRerunsReuseTheCondensation) {
  InsertionForward forward(block(), block_insertion(), block_markers());
  const InsertionPrediction base = forward.predict({});
  // The independent path: the scenario run end to end by run_simulation.
  const SimulationResult direct = run_simulation(block(), block_insertion(), block_markers());
  ASSERT_EQ(direct.steps.size() + 1, base.time_s.size());
  for (std::size_t k = 0; k < direct.steps.size(); ++k) {
    double x = 0, y = 0, z = 0;
    for (const auto& [name, value] : direct.steps[k].actor_values.at(0)) {
      if (name == "needle_tip_x_mm") x = value;
      if (name == "needle_tip_y_mm") y = value;
      if (name == "needle_tip_z_mm") z = value;
    }
    EXPECT_LT((base.tip_mm[k + 1] - Eigen::Vector3d(x, y, z)).norm(), 1e-9) << "step " << k + 1;
    for (std::size_t m = 0; m < 2; ++m)
      EXPECT_LT((base.displacement_mm[k + 1][m] - direct.marker_displacement_mm[k + 1][m]).norm(), 1e-9);
  }
  EXPECT_NEAR(base.depth_mm.back(), 30.0, 1e-6);
  // Explicit null values are the baseline, cached.
  const InsertionPrediction null = forward.predict({{effect_names::bevel_curvature, {0.0}}});
  EXPECT_EQ((null.tip_mm.back() - base.tip_mm.back()).norm(), 0.0);
  EXPECT_EQ(forward.runs(), 1);

  // A needle-only change reuses the condensed tissue (one factorisation in all) and gives what a
  // fresh forward model gives.
  const InsertionPrediction curved = forward.predict({{effect_names::bevel_curvature, {0.01}}});
  EXPECT_EQ(forward.runs(), 2);
  EXPECT_EQ(forward.condensations(), 1);
  ScenarioSettings doubled = block_insertion(0.02);
  InsertionForward fresh(block(), doubled, block_markers());
  const InsertionPrediction expected = fresh.predict({});
  for (std::size_t k = 0; k < expected.tip_mm.size(); ++k)
    EXPECT_LT((curved.tip_mm[k] - expected.tip_mm[k]).norm(), 1e-9) << "sample " << k;
  // A stronger bevel bends the tip further toward its side (+x).
  EXPECT_GT(curved.tip_mm.back().x(), base.tip_mm.back().x() + 0.1);
  // A structural change condenses anew.
  forward.predict({{"organ_stiffness_bias:adipose", {1.5}}});
  EXPECT_EQ(forward.condensations(), 2);
}

TEST(InsertionDiagnosis, ShaftFrictionAfterAResetIsAsFreshAndDragsTheTissue) {
  InsertionForward forward(block(), block_insertion(), block_markers());
  const InsertionPrediction base = forward.predict({});
  // The same for the shaft friction (known loads on the tissue): after a reset, as fresh.
  const InsertionPrediction dragged = forward.predict({{effect_names::shaft_friction, {1.0}}});
  InsertionForward fresh_friction(block(), block_insertion(), block_markers());
  const InsertionPrediction dragged_fresh = fresh_friction.predict({{effect_names::shaft_friction, {1.0}}});
  for (std::size_t k = 0; k < dragged.tip_mm.size(); ++k) {
    EXPECT_LT((dragged.tip_mm[k] - dragged_fresh.tip_mm[k]).norm(), 1e-9) << "sample " << k;
    for (std::size_t m = 0; m < 2; ++m)
      EXPECT_LT((dragged.displacement_mm[k][m] - dragged_fresh.displacement_mm[k][m]).norm(), 1e-9) << "sample " << k;
    EXPECT_NEAR(dragged.axial_force_mN[k], 1.0 * dragged.depth_mm[k], 1e-6 + 0.1) << "sample " << k;
  }
  // Friction drags the tissue along the insertion (+z) near the path.
  EXPECT_GT(dragged.displacement_mm.back()[0].z(), base.displacement_mm.back()[0].z());
  EXPECT_EQ(forward.condensations(), 1);
}

TEST(InsertionDiagnosis, TipFilesRoundTripAndBadFilesAreRefused) {
  InsertionPrediction p;
  for (int k = 0; k <= 10; ++k) {
    p.time_s.push_back(k);
    p.depth_mm.push_back(std::max(0.0, k - 0.5));
    p.tip_mm.push_back({0.01 * k * k, 0.0, k - 0.5});
  }
  p.scenario_depth_mm = 9.5;
  const InsertionMeasurements m = synthesize_insertion_measurements(p, {}, ultrasound(), 3, true, false);
  EXPECT_EQ(m.tip.size(), 20u);  // t = 0.5 .. 10 s with the tip in tissue (depth > 0)
  const fs::path dir = fs::temp_directory_path() / "prostasim_insertion_files";
  fs::create_directories(dir);
  m.write(dir / "tip.csv", std::nullopt);
  const InsertionMeasurements back = InsertionMeasurements::read(dir / "tip.csv", std::nullopt);
  ASSERT_EQ(back.tip.size(), m.tip.size());
  for (std::size_t i = 0; i < m.tip.size(); ++i) EXPECT_LT((back.tip[i].tip_mm - m.tip[i].tip_mm).norm(), 1e-5);
  check_insertion_measurements(back, p);

  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return dir / name;
  };
  auto refused = [&](const fs::path& file, const std::string& words) {
    try {
      const InsertionMeasurements bad = InsertionMeasurements::read(file, std::nullopt);
      check_insertion_measurements(bad, p, 3);
      ADD_FAILURE() << file << " accepted";
    } catch (const pipeline::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(file.filename().string()), std::string::npos) << e.what();
    }
  };
  refused(write("no_z.csv", "time_s,depth_mm,x_mm,y_mm\n1,0.5,0,0\n"), "z_mm");
  refused(write("cm.csv", "time_s,depth_mm,x_cm,y_mm,z_mm\n1,0.5,0,0,0\n"), "unit mismatch");
  refused(write("depth_cm.csv", "time_s,depth_cm,x_mm,y_mm,z_mm\n1,0.05,0,0,0\n"), "unit mismatch");
  refused(write("deep.csv", "time_s,depth_mm,x_mm,y_mm,z_mm\n1,0.5,0,0,0\n2,1.5,0,0,0\n3,25,0,0,0\n"),
          "beyond the scenario's insertion depth");
  // Depth in cm labelled mm: it disagrees with the device's depth at that time.
  refused(write("scaled.csv", "time_s,depth_mm,x_mm,y_mm,z_mm\n4,0.35,0,0,0\n6,0.55,0,0,0\n8,0.75,0,0,0\n"),
          "disagrees with the scenario's insertion");
  refused(write("few.csv", "time_s,depth_mm,x_mm,y_mm,z_mm\n1,0.5,0,0,0\n2,1.5,0,0,0\n"), "too few");
  refused(write("back.csv", "time_s,depth_mm,x_mm,y_mm,z_mm\n1,0.5,0,0,0\n2,0.2,0,0,0\n"), "decreases");
}

TEST(InsertionDiagnosis, NamesAHiddenBevelCurvatureAndLeavesNoiseAlone) {
  InsertionForward forward(block(), block_insertion(), block_markers());
  const std::vector<EffectSpec> candidates = block_candidates(forward);
  DiagnosisOptions options;
  options.held_out = HeldOutScheme::fit_prefix_predict_rest;
  options.max_rounds = 2;
  struct Trial {
    double delta;
    unsigned seed;
  };
  for (const Trial& trial : {Trial{0.01, 5}, Trial{-0.006, 6}, Trial{0.0, 7}}) {
    EffectValues hidden;
    if (trial.delta != 0.0) hidden[effect_names::bevel_curvature] = {trial.delta};
    const InsertionMeasurements measured =
        synthesize_insertion_measurements(forward.predict(hidden), block_markers(), ultrasound(), trial.seed, true, true);
    const InsertionSignal signal = insertion_signal(forward.predict(hidden), forward.predict({}), measured, ultrasound());
    std::cout << "hidden delta_kappa " << trial.delta << ": tip SNR " << signal.tip_snr << ", max "
              << signal.tip_max_mm << " mm\n";
    const Observations o = make_insertion_observations(measured, ultrasound());
    const ForwardModel model = [&](const EffectValues& v) {
      return predicted_insertion_observations(forward.predict(v), measured);
    };
    const DiagnosisResult r = diagnose(model, o, candidates, options);
    const double final_rmse = insertion_errors(measured, forward.predict(r.final_values), ultrasound()).tip_rmse_mm;
    const double noise_rmse = std::sqrt(3.0) * ultrasound().tip_sigma_mm;
    if (trial.delta == 0.0) {
      EXPECT_TRUE(r.added_effects.empty()) << r.conclusion;
    } else {
      ASSERT_FALSE(r.added_effects.empty()) << r.conclusion;
      EXPECT_EQ(r.added_effects.front(), effect_names::bevel_curvature) << r.conclusion;
      const double fitted = r.final_values.at(effect_names::bevel_curvature).at(0);
      EXPECT_NEAR(fitted, trial.delta, 0.2 * std::abs(trial.delta)) << r.conclusion;
    }
    EXPECT_LT(final_rmse, 1.2 * noise_rmse) << r.conclusion;
  }
}
