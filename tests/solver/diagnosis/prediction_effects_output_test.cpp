// prostasim-simulate's application of a corrected model's prediction effects to force.csv,
// against the closed-form relaxation of a ramp.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <fmt/format.h>

#include "prostasim/diagnosis/prediction_effects_output.hpp"
#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace fs = std::filesystem;
using namespace prostasim;
using namespace prostasim::diagnosis;

namespace {

// A ramp F_el = rate * t up to t_ramp, then held; rows at the end of each 0.5 s step.
fs::path write_ramp_force_csv(const std::string& name, double rate, double t_ramp, double t_end) {
  const fs::path dir = fs::temp_directory_path() / ("prostasim_prediction_effects_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream f(dir / "force.csv");
  f << "time_s,guide_depth_mm,contact_force_mN,contact_force_along_travel_mN,active_contacts\n";
  for (double t = 0.5; t <= t_end + 1e-9; t += 0.5) {
    const double force = rate * std::min(t, t_ramp);
    f << fmt::format("{},{},{},{},3\n", t, 0.1 * t, force, 0.5 * force);
  }
  return dir / "force.csv";
}

// The hereditary integral of R(s) = 1 - g (1 - exp(-s / tau)) against dF = rate dt on [0, t_ramp].
double relaxed_ramp(double t, double rate, double t_ramp, double tau, double g) {
  auto primitive = [&](double s) { return s - g * (s - tau * (1.0 - std::exp(-s / tau))); };  // int_0^s R
  return rate * (primitive(t) - primitive(std::max(0.0, t - t_ramp)));
}

}  // namespace

TEST(PredictionEffectsOutput, RelaxationAddsColumnsEqualToTheClosedFormOfARampAndHold) {
  const double rate = 40.0, t_ramp = 10.0, tau = 3.0, g = 0.3;
  const fs::path csv = write_ramp_force_csv("ramp", rate, t_ramp, 20.0);
  const nlohmann::json effects = {{"viscoelastic_relaxation", {{"relaxation_time_s", tau}, {"relaxed_fraction", g}}}};
  const PredictionEffectsReport report = apply_prediction_effects(effects, "model.json", csv);
  EXPECT_TRUE(report.warnings.empty());
  ASSERT_TRUE(report.applied.contains("viscoelastic_relaxation"));

  const pipeline::CsvTable out = pipeline::CsvTable::read(csv);
  out.require_columns({"time_s", "active_contacts", "contact_force_mN", "contact_force_relaxed_mN",
                       "contact_force_along_travel_relaxed_mN"});
  ASSERT_EQ(out.row_count(), 40u);
  for (std::size_t r = 0; r < out.row_count(); ++r) {
    const double t = out.number(r, "time_s");
    const double expected = relaxed_ramp(t, rate, t_ramp, tau, g);
    EXPECT_NEAR(out.number(r, "contact_force_relaxed_mN"), expected, 1e-9 * rate * t_ramp) << "t = " << t;
    EXPECT_NEAR(out.number(r, "contact_force_along_travel_relaxed_mN"), 0.5 * expected, 1e-9 * rate * t_ramp);
    EXPECT_EQ(out.number(r, "contact_force_mN"), rate * std::min(t, t_ramp));  // elastic column kept
  }
  // Long after the ramp the force relaxes toward (1 - g) of the elastic one.
  EXPECT_LT(out.number(39, "contact_force_relaxed_mN"), out.number(19, "contact_force_relaxed_mN"));
  EXPECT_GT(out.number(39, "contact_force_relaxed_mN"), (1.0 - g) * rate * t_ramp);

  // Applying twice replaces the relaxed columns instead of adding more.
  apply_prediction_effects(effects, "model.json", csv);
  EXPECT_EQ(pipeline::CsvTable::read(csv).columns().size(), out.columns().size());
}

TEST(PredictionEffectsOutput, NothingToApplyLeavesTheFileAndBadEntriesAreNamed) {
  const fs::path csv = write_ramp_force_csv("bad", 10.0, 5.0, 5.0);
  std::ifstream before_stream(csv);
  const std::string before((std::istreambuf_iterator<char>(before_stream)), {});
  EXPECT_TRUE(apply_prediction_effects(nlohmann::json::object(), "model.json", csv).applied.empty());

  const nlohmann::json blend = {{"hyperelastic_material", {{"neo_hookean_blend", 1.0}}}};
  const auto report = apply_prediction_effects(blend, "model.json", csv);
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_NE(report.warnings[0].find("--formulation neo_hookean"), std::string::npos);

  const nlohmann::json missing = {{"viscoelastic_relaxation", {{"relaxation_time_s", 2.0}}}};
  try {
    apply_prediction_effects(missing, "case/model_corrected.json", csv);
    FAIL() << "a relaxation without its fraction was accepted";
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("case/model_corrected.json"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("relaxed_fraction"), std::string::npos) << e.what();
  }
  std::ifstream after_stream(csv);
  const std::string after((std::istreambuf_iterator<char>(after_stream)), {});
  EXPECT_EQ(before, after);

  const auto no_guide = apply_prediction_effects(
      {{"viscoelastic_relaxation", {{"relaxation_time_s", 2.0}, {"relaxed_fraction", 0.2}}}}, "model.json",
      csv.parent_path() / "absent.csv");
  EXPECT_EQ(no_guide.warnings.size(), 1u);
}
