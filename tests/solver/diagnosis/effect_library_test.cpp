// The candidate effects of the diagnosis on the small lumen box: null values change nothing,
// springs resist only tangential motion, a uniform stiffness factor scales only the force under
// displacement control, the interface layer is where it should be, and the hereditary integral
// matches its closed form.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

#include "scenario_test_meshes.hpp"
#include "prostasim/contact/contact_surface.hpp"
#include "prostasim/diagnosis/effect_library.hpp"
#include "prostasim/diagnosis/effect_relaxation.hpp"
#include "prostasim/diagnosis/indentation_forward.hpp"
#include "prostasim/pipeline/errors.hpp"

using namespace prostasim;
using namespace prostasim::contact;
using namespace prostasim::scenario;
using namespace prostasim::diagnosis;

namespace {

const ScenarioModel& small_box() {
  static const ScenarioModel model = make_lumen_box_model();
  return model;
}

ScenarioSettings box_settings(double travel_mm = 1.0) {
  ScenarioSettings s = prostasim::testing::lumen_box_guide_push(travel_mm);
  s.hold_s = 1.0;
  return s;
}

std::vector<MarkerDefinition> box_markers() {
  return {{1, {20, 22, 12}}, {2, {20, 30, 12}}, {3, {12, 28, 15}}, {4, {28, 33, 10}}};
}

InterfacePair box_pair() { return {"prostate", "adipose"}; }

double max_difference(const IndentationPrediction& a, const IndentationPrediction& b) {
  double worst = 0.0;
  for (std::size_t k = 0; k < a.time_s.size(); ++k)
    for (std::size_t m = 0; m < a.marker_ids.size(); ++m)
      worst = std::max(worst, (a.displacement_mm[k][m] - b.displacement_mm[k][m]).norm());
  return worst;
}

}  // namespace

TEST(EffectLibrary, SpecsCoverEveryCandidateWithNullInsideRange) {
  const auto specs = indentation_effect_specs(small_box(), box_pair());
  std::vector<std::string> names;
  for (const auto& s : specs) {
    names.push_back(s.name);
    for (const auto& p : s.parameters) {
      EXPECT_LE(p.lower, p.null_value) << s.name;
      EXPECT_GE(p.upper, p.null_value) << s.name;
      EXPECT_NE(p.name.find('_'), std::string::npos) << "unit-named: " << p.name;
    }
  }
  for (const char* expected : {"boundary_penalty", "hyperelastic_material", "organ_stiffness_bias:adipose",
                               "organ_stiffness_bias:prostate", "viscoelastic_relaxation", "interface_sliding"})
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
  // Without the pair's organs there is no interface candidate.
  const auto none = indentation_effect_specs(small_box(), {"prostate", "rectal_wall"});
  for (const auto& s : none) EXPECT_NE(s.name, "interface_sliding");
}

TEST(EffectLibrary, ParsesEffectTextAndJsonAndRefusesBadValues) {
  const auto specs = indentation_effect_specs(small_box(), box_pair());
  const auto v = parse_effect_values("boundary_penalty=0.5; viscoelastic_relaxation=4,0.3", specs);
  ASSERT_EQ(v.size(), 2u);
  EXPECT_DOUBLE_EQ(v.at("boundary_penalty")[0], 0.5);
  EXPECT_DOUBLE_EQ(v.at("viscoelastic_relaxation")[1], 0.3);
  const auto j = parse_effect_values(R"({"viscoelastic_relaxation": {"relaxed_fraction": 0.2}})", specs);
  EXPECT_DOUBLE_EQ(j.at("viscoelastic_relaxation")[0], 3.0);  // the null relaxation time
  EXPECT_THROW(parse_effect_values("no_such_effect=1", specs), pipeline::InputError);
  EXPECT_THROW(parse_effect_values("boundary_penalty=-1", specs), pipeline::InputError);       // outside range
  EXPECT_THROW(parse_effect_values("viscoelastic_relaxation=4", specs), pipeline::InputError);  // one of two values
  EXPECT_THROW(parse_effect_values("boundary_penalty=abc", specs), pipeline::InputError);
  EXPECT_TRUE(parse_effect_values("", specs).empty());
  // JSON round trip.
  EXPECT_EQ(effect_values_from_json(effect_values_to_json(v, specs), specs, "test"), v);
}

TEST(EffectLibrary, TangentialSpringsResistNoNormalMotion) {
  const ScenarioModel& model = small_box();
  const double k = 0.7;
  const auto springs = tangential_boundary_springs(model, k);
  ASSERT_FALSE(springs.empty());
  double total_area = 0.0;
  std::vector<int> set = model.node_set("outer_boundary");
  std::sort(set.begin(), set.end());
  for (const auto& tri : boundary_triangles(model.mesh, set)) total_area += tri.area_mm2;
  double trace_sum = 0.0;
  for (const auto& s : springs) {
    EXPECT_LT((s.stiffness - s.stiffness.transpose()).norm(), 1e-12);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(s.stiffness);
    // A projector times k A: one zero eigenvalue (the normal), two equal ones.
    EXPECT_NEAR(eigen.eigenvalues()[0], 0.0, 1e-9 * eigen.eigenvalues()[2]);
    EXPECT_NEAR(eigen.eigenvalues()[1], eigen.eigenvalues()[2], 1e-9 * eigen.eigenvalues()[2]);
    trace_sum += s.stiffness.trace();
  }
  // trace(k A (I - n n^T)) = 2 k A, and the nodal areas add up to the surface's area.
  EXPECT_NEAR(trace_sum, 2.0 * k * total_area, 1e-8 * trace_sum);
  EXPECT_TRUE(tangential_boundary_springs(model, 0.0).empty());
}

TEST(EffectLibrary, NullValuesReproduceTheBaselineExactly) {
  IndentationForward forward(small_box(), box_settings(), box_markers(), {0.1, 0.0, box_pair()});
  const auto baseline = forward.predict({});
  EffectValues nulls;
  for (const auto& s : forward.candidates()) {
    std::vector<double> v;
    for (const auto& p : s.parameters) v.push_back(p.null_value);
    nulls[s.name] = v;
  }
  const ScenarioModel applied = apply_structural_effects(small_box(), nulls, forward.candidates(), box_pair());
  EXPECT_EQ(applied.springs.size(), small_box().springs.size());
  EXPECT_EQ(applied.mesh.tet_organ, small_box().mesh.tet_organ);
  const auto with_nulls = forward.predict(nulls);
  EXPECT_EQ(max_difference(baseline, with_nulls), 0.0);
  EXPECT_EQ(baseline.force_mN, with_nulls.force_mN);
  EXPECT_GT(baseline.force_mN.back(), 0.0);
  EXPECT_GT(baseline.displacement_mm.back()[0].norm(), 0.1);
}

TEST(EffectLibrary, UniformStiffnessFactorScalesOnlyTheForce) {
  // Displacement-controlled frictionless contact on a linear body: multiplying every modulus by c
  // leaves the displacements unchanged and multiplies the contact force by c.
  IndentationForward forward(small_box(), box_settings(), box_markers(), {0.1, 0.0, box_pair()});
  const auto baseline = forward.predict({});
  const auto scaled = forward.predict({{"organ_stiffness_bias:adipose", {2.0}}, {"organ_stiffness_bias:prostate", {2.0}}});
  EXPECT_LT(max_difference(baseline, scaled), 1e-6);
  for (std::size_t k = 1; k < baseline.time_s.size(); ++k)
    EXPECT_NEAR(scaled.force_mN[k], 2.0 * baseline.force_mN[k], 1e-5 * std::abs(baseline.force_mN[k]) + 1e-6);
  // One organ alone changes the displacement pattern.
  const auto prostate = forward.predict({{"organ_stiffness_bias:prostate", {2.0}}});
  EXPECT_GT(max_difference(baseline, prostate), 1e-3);
}

TEST(EffectLibrary, BoundaryPenaltyReducesTransversalMotionAndStiffensTheForce) {
  IndentationForward forward(small_box(), box_settings(), box_markers(), {0.1, 0.0, box_pair()});
  const auto baseline = forward.predict({});
  const auto penalised = forward.predict({{"boundary_penalty", {2.0}}});
  EXPECT_GT(penalised.force_mN.back(), baseline.force_mN.back());
  EXPECT_GT(max_difference(baseline, penalised), 1e-3);
}

TEST(EffectLibrary, InterfaceLayerRelabelsTheTetrahedraTouchingTheInterface) {
  const ScenarioModel& model = small_box();
  const auto specs = indentation_effect_specs(model, box_pair());
  const auto tets = interface_tetrahedra(model.mesh, 2, 1);
  ASSERT_FALSE(tets.empty());
  const ScenarioModel soft = apply_structural_effects(model, {{"interface_sliding", {0.1}}}, specs, box_pair());
  int relabelled = 0;
  for (std::size_t t = 0; t < model.mesh.tets.size(); ++t)
    if (soft.mesh.tet_organ[t] != model.mesh.tet_organ[t]) ++relabelled;
  EXPECT_EQ(relabelled, static_cast<int>(tets.size()));
  // Two new organs, each a tenth of its parent's modulus.
  ASSERT_EQ(soft.materials.size(), model.materials.size() + 2);
  for (const auto& [id, name] : soft.mesh.organ_names) {
    if (name == "prostate_interface_layer") EXPECT_DOUBLE_EQ(soft.materials.at(id).young_modulus_kpa, 7.5);
    if (name == "adipose_interface_layer") EXPECT_DOUBLE_EQ(soft.materials.at(id).young_modulus_kpa, 1.0);
  }
  IndentationForward forward(model, box_settings(), box_markers(), {0.1, 0.0, box_pair()});
  EXPECT_GT(max_difference(forward.predict({}), forward.predict({{"interface_sliding", {0.1}}})), 1e-3);
}

TEST(EffectLibrary, RelaxationMatchesTheClosedFormOfARampAndHold) {
  // F_el = c t up to T, then held: F(t > T) = c [(1 - g) T + g tau (exp(-(t - T)/tau) - exp(-t/tau))].
  const double c = 3.0, T = 4.0, tau = 1.7, g = 0.35;
  std::vector<double> t, f;
  for (int k = 0; k <= 40; ++k) {
    t.push_back(0.25 * k);
    f.push_back(c * std::min(t.back(), T));
  }
  const auto relaxed = relax_force(t, f, tau, g);
  for (std::size_t k = 0; k < t.size(); ++k) {
    const double s = std::min(t[k], T);
    const double exact = c * ((1 - g) * s + g * tau * (std::exp(-(t[k] - s) / tau) - std::exp(-t[k] / tau)));
    EXPECT_NEAR(relaxed[k], exact, 1e-12 * c * T) << "t = " << t[k];
  }
  EXPECT_NEAR(relaxed.back(), c * T * (1 - g), 0.01 * c * T);  // long after: the relaxed share
  EXPECT_EQ(relax_force(t, f, tau, 0.0), f);                    // no relaxation, no change
}

TEST(EffectLibrary, RelaxationChangesOnlyTheForce) {
  IndentationForward forward(small_box(), box_settings(), box_markers(), {0.1, 0.0, box_pair()});
  const auto baseline = forward.predict({});
  const auto relaxed = forward.predict({{"viscoelastic_relaxation", {0.5, 0.3}}});
  EXPECT_EQ(max_difference(baseline, relaxed), 0.0);
  EXPECT_LT(relaxed.force_mN.back(), 0.8 * baseline.force_mN.back());
  EXPECT_EQ(forward.elastic_runs(), 1);  // relaxation needs no new simulation
}

TEST(EffectLibrary, OneStepFromTheNullGoesUpUnlessTheNullIsTheRangesUpperEnd) {
  EffectSpec spec{"two", "", {{"a_kpa", 0.0, 0.0, 5.0, 0.005, ""}, {"b_factor", 1.0, 0.02, 1.0, 0.005, ""}}};
  EXPECT_EQ(one_step_from_null(spec, 0), (std::vector<double>{0.005, 1.0}));
  EXPECT_EQ(one_step_from_null(spec, 1), (std::vector<double>{0.0, 0.995}));
}
