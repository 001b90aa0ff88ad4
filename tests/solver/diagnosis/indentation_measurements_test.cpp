// Synthetic measurements and their exchange files: noise of the stated size, exact round trips,
// clear errors on unit mismatches and bad files, and a diagnosis on the lumen box that names a
// hidden stiffness bias and leaves a noise-only data set alone.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "scenario_test_meshes.hpp"
#include "prostasim/diagnosis/indentation_measurements.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "test_paths.hpp"

using namespace prostasim;
using namespace prostasim::contact;
using namespace prostasim::scenario;
using namespace prostasim::diagnosis;
namespace fs = std::filesystem;

namespace {

const ScenarioModel& box() {
  static const ScenarioModel model = make_lumen_box_model();
  return model;
}

ScenarioSettings settings() {
  ScenarioSettings s = prostasim::testing::lumen_box_guide_push(2.0);
  s.hold_s = 2.0;
  return s;
}

std::vector<MarkerDefinition> markers() {
  return {{1, {20, 22, 12}}, {2, {20, 30, 12}}, {3, {12, 28, 15}}, {4, {28, 33, 10}}, {5, {20, 37, 20}}};
}

InstrumentNoise noise() {
  InstrumentNoise n;
  n.marker_sigma_mm = 0.02;
  n.force_sigma_mN = 2.0;
  n.marker_interval_s = 0.25;
  n.force_interval_s = 0.25;
  return n;
}

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("prostasim_twin_test_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

void write_file(const fs::path& path, const std::string& text) { std::ofstream(path) << text; }

}  // namespace

TEST(IndentationMeasurements, NoiseHasTheInstrumentSizeAndTheNoiseFreeDataMatchThePrediction) {
  IndentationForward forward(box(), settings(), markers(), {0.1, 0.0, {"prostate", "adipose"}});
  const auto p = forward.predict({});
  const auto clean = synthesize_indentation_measurements(p, markers(), noise(), 1, false);
  const Observations o = make_indentation_observations(clean, noise());
  EXPECT_LT((o.values - predicted_indentation_observations(p, clean)).cwiseAbs().maxCoeff(), 1e-12);
  const auto noisy = synthesize_indentation_measurements(p, markers(), noise(), 1, true);
  const Observations n = make_indentation_observations(noisy, noise());
  const Eigen::VectorXd z = (n.values - o.values).cwiseQuotient(n.sigma);
  const double rms = std::sqrt(z.squaredNorm() / z.size());
  EXPECT_NEAR(rms, 1.0, 4.0 / std::sqrt(static_cast<double>(z.size())));  // about 4 standard errors
  // Samples every 0.25 s over 4 + 2 s, every marker.
  EXPECT_EQ(clean.markers.size(), 25u * markers().size());
  EXPECT_EQ(clean.force.size(), 25u);
  // Groups: marker ids, force in negative blocks of its own.
  EXPECT_EQ(o.group.front(), 1);
  EXPECT_LT(o.group.back(), 0);
  // Different seeds, different noise; same seed, same noise.
  EXPECT_EQ(synthesize_indentation_measurements(p, markers(), noise(), 1).markers[7].displacement_mm,
            noisy.markers[7].displacement_mm);
  EXPECT_NE(synthesize_indentation_measurements(p, markers(), noise(), 2).markers[7].displacement_mm,
            noisy.markers[7].displacement_mm);
}

TEST(IndentationMeasurements, ExchangeFilesRoundTripAndBadFilesAreNamed) {
  const fs::path dir = scratch("files");
  IndentationMeasurements m;
  m.reference_position_mm = {{1, {1, 2, 3}}, {2, {4, 5, 6}}};
  m.markers = {{1, 0.0, {0, 0, 0}}, {2, 0.0, {0.1, 0, 0}}, {1, 0.5, {0.01, 0.2, -0.03}}, {2, 0.5, {0.02, 0.3, 0.0}}};
  m.force = {{0.0, 0.0}, {0.5, 12.5}};
  m.write(dir / "markers.csv", dir / "force.csv");
  const auto back = IndentationMeasurements::read(dir / "markers.csv", dir / "force.csv");
  ASSERT_EQ(back.markers.size(), 4u);
  EXPECT_NEAR((back.reference_position_mm.at(2) - Eigen::Vector3d(4, 5, 6)).norm(), 0.0, 1e-5);
  EXPECT_NEAR(back.force[1].force_mN, 12.5, 1e-9);
  EXPECT_EQ(back.marker_ids(), (std::vector<int>{1, 2}));

  auto expect_error = [&](const std::string& markers_text, const std::string& force_text, const std::string& words) {
    write_file(dir / "bad_markers.csv", markers_text);
    write_file(dir / "bad_force.csv", force_text);
    try {
      IndentationMeasurements::read(dir / "bad_markers.csv", dir / "bad_force.csv");
      ADD_FAILURE() << "no error for: " << words;
    } catch (const pipeline::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  const std::string good_force = "time_s,contact_force_mN\n0,0\n";
  expect_error("time_s,marker,dx_cm,dy_cm,dz_cm\n0,1,0,0,0\n", good_force, "unit mismatch: column \"dx_cm\"");
  expect_error("time_s,marker,dx,dy,dz\n0,1,0,0,0\n", good_force, "unit mismatch");
  expect_error("time_ms,marker,dx_mm,dy_mm,dz_mm\n0,1,0,0,0\n", good_force, "\"time_ms\"");
  expect_error("time_s,marker,dx_mm,dy_mm,dz_mm\n0,1,0,0,0\n", "time_s,contact_force_N\n0,0\n", "contact_force_N");
  expect_error("time_s,marker,dx_mm,dy_mm,dz_mm\n1,1,0,0,0\n0.5,1,0,0,0\n", good_force, "does not increase");
  expect_error("time_s,marker,dx_mm,dy_mm,dz_mm\n0,1,0,abc,0\n", good_force, "bad_markers.csv");
  expect_error("time_s,marker,x_mm,y_mm,z_mm,dx_mm,dy_mm,dz_mm\n0,1,0,0,0,0,0,0\n1,1,5,0,0,1,0,0\n", good_force,
               "positions and displacements disagree");
}

TEST(IndentationMeasurements, InstrumentNoiseFileIsReadAndCheckedAndTheBundledOneHasTheStudyValues) {
  const auto bundled = read_instrument_noise(prostasim::testing::source_dir() / "data" / "instruments.json");
  EXPECT_DOUBLE_EQ(bundled.marker_sigma_mm, 0.08);
  EXPECT_DOUBLE_EQ(bundled.tip_sigma_mm, 0.1);
  EXPECT_GT(bundled.force_sigma_mN, 0.0);
  const fs::path dir = scratch("noise");
  write_file(dir / "n.json", R"({"camera_marker_tracking": {"sigma_mm_per_axis": -1, "sample_interval_s": 0.5},
      "ultrasound_tip_tracking": {"sigma_mm_per_axis": 0.1}, "load_cell": {"sigma_mN": 5, "sample_interval_s": 0.5}})");
  EXPECT_THROW(read_instrument_noise(dir / "n.json"), pipeline::InputError);
}

TEST(IndentationMeasurements, DiagnosisOnTheBoxNamesAHiddenStiffnessBiasAndLeavesNoiseAlone) {
  IndentationForward forward(box(), settings(), markers(), {0.1, 0.0, {"prostate", "adipose"}});
  const auto truth = forward.predict({{"organ_stiffness_bias:adipose", {1.5}}});
  const auto measured = synthesize_indentation_measurements(truth, markers(), noise(), 5);
  const Observations o = make_indentation_observations(measured, noise());
  const ForwardModel model = [&](const EffectValues& v) { return predicted_indentation_observations(forward.predict(v), measured); };
  // The neo-Hookean candidate is left out here: it needs dynamic runs (slow for a unit test).
  std::vector<EffectSpec> candidates;
  for (const auto& s : forward.candidates())
    if (s.name != effect_names::hyperelastic_material) candidates.push_back(s);
  const auto result = diagnose(model, o, candidates);
  ASSERT_FALSE(result.added_effects.empty()) << result.conclusion;
  EXPECT_EQ(result.added_effects.front(), "organ_stiffness_bias:adipose") << result.conclusion;
  EXPECT_NEAR(result.final_values.at("organ_stiffness_bias:adipose")[0], 1.5, 0.2 * 0.5);
  EXPECT_GT(result.final_p_value, 0.01);

  const auto null = synthesize_indentation_measurements(forward.predict({}), markers(), noise(), 6);
  const ForwardModel null_model = [&](const EffectValues& v) { return predicted_indentation_observations(forward.predict(v), null); };
  const auto nothing = diagnose(null_model, make_indentation_observations(null, noise()), candidates);
  EXPECT_TRUE(nothing.added_effects.empty()) << nothing.conclusion;
}
