#pragma once
// The candidate physical effects of the discrepancy workflow: each one a real extension of the
// forward model with one or two unit-named parameters, a documented range and a null value at
// which the model is exactly the baseline. The same code switches them on for prostasim-twin
// (hidden effects in synthetic measurements) and prostasim-diagnose (candidates to fit).
//
//   boundary_penalty              springs on "outer_boundary" nodes resisting tangential motion,
//                                 k_node = k_area * A_node * (I - n n^T)
//   hyperelastic_material         neo-Hookean soft tissue (C10 = E/(4(1+nu)), D1 = 6(1-2nu)/E from
//                                 each organ's E and nu); blend s of the two predictions (s = 1: NH)
//   organ_stiffness_bias:<organ>  factor on that organ's Young's modulus
//   viscoelastic_relaxation       one Prony term on the guide force (hereditary integral)
//   interface_sliding             a thin compliant layer at the prostate-rectal wall interface
//
// Structural effects (springs, moduli, relabelled tetrahedra, formulation) change the model;
// the hyperelastic blend and the relaxation act on predictions (indentation_forward.hpp applies them).
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/scenario/scenario_model.hpp"

namespace prostasim::diagnosis {

namespace effect_names {
inline constexpr const char* boundary_penalty = "boundary_penalty";
inline constexpr const char* hyperelastic_material = "hyperelastic_material";
inline constexpr const char* organ_stiffness_bias_prefix = "organ_stiffness_bias:";
inline constexpr const char* viscoelastic_relaxation = "viscoelastic_relaxation";
inline constexpr const char* interface_sliding = "interface_sliding";
// Needle insertion (insertion_forward.hpp): they change the needle, not the tissue model.
inline constexpr const char* bevel_curvature = "bevel_curvature";
inline constexpr const char* shaft_friction = "shaft_friction";
}  // namespace effect_names

// The organs whose shared interface interface_sliding softens.
struct InterfacePair {
  std::string organ_a = "prostate";
  std::string organ_b = "rectal_wall";
};

// Every candidate that applies to this model: organ_stiffness_bias for each soft organ present,
// interface_sliding only when both organs of the pair are present and touch.
std::vector<EffectSpec> indentation_effect_specs(const scenario::ScenarioModel& model, const InterfacePair& pair = {});

// The spec of one named effect from `specs`; InputError listing the known names otherwise.
const EffectSpec& find_effect(const std::vector<EffectSpec>& specs, const std::string& name);

// The spec's values at its null with parameter p one finite-difference step on (downward where
// the null is the range's upper end): the step of the floor's candidate directions and the mesh gains.
std::vector<double> one_step_from_null(const EffectSpec& spec, std::size_t p);

// "name=v1,v2;name2=v" (values in the order of the spec's parameters, all required) or a JSON
// object {"name": [v1, v2] | v | {"param_name": v}}. InputError on unknown effects, wrong counts,
// values outside the documented range.
EffectValues parse_effect_values(const std::string& text, const std::vector<EffectSpec>& specs);
EffectValues effect_values_from_json(const nlohmann::json& j, const std::vector<EffectSpec>& specs,
                                     const std::string& source);
// {"name": {"param_name": v, ...}, ...}
nlohmann::json effect_values_to_json(const EffectValues& values, const std::vector<EffectSpec>& specs);
// "boundary_penalty (boundary_stiffness_kpa_per_mm = 0.5)"
std::string describe_effect_values(const EffectValues& values, const std::vector<EffectSpec>& specs);

// The value of parameter `index` of `effect`, or its null value when the effect is not set.
double effect_parameter(const EffectValues& values, const std::vector<EffectSpec>& specs,
                        const std::string& effect, std::size_t index);
// True when every parameter of every effect equals its null value.
bool is_null(const EffectValues& values, const std::vector<EffectSpec>& specs);
// The values that change the elastic model (everything except the prediction-level ones:
// the hyperelastic blend and the relaxation, and the needle's bevel and friction), as a
// canonical cache key.
std::string structural_key(const EffectValues& values, const std::vector<EffectSpec>& specs);

// Tangential penalty springs on the "outer_boundary" nodes (boundary_penalty.hpp): per node
// k * A * (I - n n^T) with A a third of the touching boundary-triangle areas and n their
// area-weighted outward normal. k in kPa/mm (= mN/mm^3), so k A is in mN/mm.
std::vector<fem::NodeSpring> tangential_boundary_springs(const scenario::ScenarioModel& model, double stiffness_kpa_per_mm);

// Tetrahedra of organ a or b with a node on their shared interface (a node of both organs).
std::vector<int> interface_tetrahedra(const meshing::TetMesh& mesh, int organ_a, int organ_b);

// A copy of the model with the structural effects switched on: organ moduli scaled, tangential
// boundary springs added (to any springs the model has), interface tetrahedra moved to two new
// organs "<organ>_interface_layer" with factor times their organ's modulus.
scenario::ScenarioModel apply_structural_effects(const scenario::ScenarioModel& base, const EffectValues& values,
                                       const std::vector<EffectSpec>& specs, const InterfacePair& pair = {});

// True when every soft organ of the model uses the linear law (the model-wide element and each
// organ's own law): only then is hyperelastic_material a change of the model.
bool all_tissue_linear(const scenario::ScenarioModel& model);
// The model with every soft organ neo-Hookean (Material::law), with the organ's own E and nu:
// CalculiX's NEO HOOKE with C10 = E/(4(1+nu)), D1 = 6(1-2nu)/E, the law the twin's hidden
// hyperelastic_material makes its truth with.
scenario::ScenarioModel with_neo_hookean_tissue(scenario::ScenarioModel model);

}  // namespace prostasim::diagnosis
