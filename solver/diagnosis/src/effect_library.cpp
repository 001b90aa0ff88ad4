#include "prostasim/diagnosis/effect_library.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include <fmt/format.h>

#include "prostasim/fem/boundary_penalty.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::diagnosis {
namespace {

std::string trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t\n\r");
  if (first == std::string::npos) return "";
  const auto last = s.find_last_not_of(" \t\n\r");
  return s.substr(first, last - first + 1);
}

std::vector<std::string> split(const std::string& s, char separator) {
  std::vector<std::string> parts;
  std::stringstream stream(s);
  std::string part;
  while (std::getline(stream, part, separator)) parts.push_back(trim(part));
  return parts;
}

int organ_id(const meshing::TetMesh& mesh, const std::string& name) {
  for (const auto& [id, organ] : mesh.organ_names)
    if (organ == name) return id;
  return -1;
}

void check_in_range(const EffectSpec& spec, std::size_t i, double value, const std::string& source) {
  const EffectParameter& p = spec.parameters[i];
  PROSTASIM_CHECK(std::isfinite(value) && value >= p.lower && value <= p.upper, pipeline::InputError,
                  fmt::format("{}: {} {} = {} is outside its documented range [{}, {}]", source, spec.name,
                              p.name, value, p.lower, p.upper));
}

}  // namespace

std::vector<EffectSpec> indentation_effect_specs(const scenario::ScenarioModel& model, const InterfacePair& pair) {
  std::vector<EffectSpec> specs;
  specs.push_back({effect_names::boundary_penalty,
                   "penalty springs on the phantom's outer boundary resisting tangential (transversal) "
                   "motion; stiffness per boundary area",
                   {{"boundary_stiffness_kpa_per_mm", 0.0, 0.0, 5.0, 0.005,
                     "tangential spring stiffness per unit boundary area (kPa/mm = mN/mm^3)", 0.5}}});
  // The neo-Hookean element has per-element volumetric strain: its run would differ from a
  // nodal-averaged linear model by the discretisation too, so the effect is offered only beside
  // per-element volumetric strain.
  if (all_tissue_linear(model) && model.volumetric == fem::VolumetricStrain::element)
    specs.push_back({effect_names::hyperelastic_material,
                     "neo-Hookean (compressible, large-strain) instead of linear soft tissue, C10 = E/(4(1+nu)), "
                     "D1 = 6(1-2nu)/E from each organ's E and nu; parameter: blend s of the two predictions "
                     "(s = 1 is the neo-Hookean model)",
                     {{"neo_hookean_blend", 0.0, 0.0, 2.0, 0.01,
                       "fraction of the neo-Hookean-minus-linear prediction (1 = neo-Hookean)", 1.0}}});
  for (const auto& [id, material] : model.materials) {
    const auto name = model.mesh.organ_names.find(id);
    if (name == model.mesh.organ_names.end()) continue;
    if (name->second.find("_interface_layer") != std::string::npos) continue;
    specs.push_back({std::string(effect_names::organ_stiffness_bias_prefix) + name->second,
                     fmt::format("mis-estimated Young's modulus of the {} (elastography bias), {} kPa in "
                                 "the model",
                                 name->second, material.young_modulus_kpa),
                     {{"stiffness_factor", 1.0, 0.3, 3.0, 0.005,
                       "factor on the organ's Young's modulus", 1.3}}});
  }
  specs.push_back({effect_names::viscoelastic_relaxation,
                   "one Prony term R(t) = 1 - g (1 - exp(-t/tau)) on the guide force (homogeneous "
                   "relaxation: marker displacements unchanged under displacement control)",
                   {{"relaxation_time_s", 3.0, 0.3, 30.0, 0.01, "Prony relaxation time tau (s)"},
                    {"relaxed_fraction", 0.0, 0.0, 0.9, 0.001,
                     "Prony g: share of the instantaneous force that relaxes away", 0.2}}});
  const int a = organ_id(model.mesh, pair.organ_a), b = organ_id(model.mesh, pair.organ_b);
  if (a >= 0 && b >= 0 && model.materials.count(a) && model.materials.count(b) &&
      !interface_tetrahedra(model.mesh, a, b).empty()) {
    specs.push_back({effect_names::interface_sliding,
                     fmt::format("sliding instead of tied {}-{} interface, as a thin compliant layer: the "
                                 "tetrahedra touching the interface get a stiffness factor",
                                 pair.organ_a, pair.organ_b),
                     {{"interface_stiffness_factor", 1.0, 0.02, 1.0, 0.005,
                       "factor on the moduli of the interface layer (1 = tied)", 0.2}}});
  }
  return specs;
}

const EffectSpec& find_effect(const std::vector<EffectSpec>& specs, const std::string& name) {
  for (const auto& spec : specs)
    if (spec.name == name) return spec;
  std::string known;
  for (const auto& spec : specs) known += (known.empty() ? "" : ", ") + spec.name;
  throw pipeline::InputError(fmt::format("unknown effect \"{}\" for this model (known: {})", name, known));
}

std::vector<double> one_step_from_null(const EffectSpec& spec, std::size_t p) {
  std::vector<double> values;
  for (const auto& q : spec.parameters) values.push_back(q.null_value);
  const EffectParameter& q = spec.parameters.at(p);
  values[p] += q.null_value + q.step <= q.upper ? q.step : -q.step;
  return values;
}

EffectValues parse_effect_values(const std::string& text, const std::vector<EffectSpec>& specs) {
  const std::string trimmed = trim(text);
  if (trimmed.empty()) return {};
  if (trimmed.front() == '{') {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(trimmed);
    } catch (const nlohmann::json::exception& e) {
      throw pipeline::InputError(fmt::format("--effects: not valid JSON: {}", e.what()));
    }
    return effect_values_from_json(j, specs, "--effects");
  }
  EffectValues values;
  for (const std::string& item : split(trimmed, ';')) {
    if (item.empty()) continue;
    const auto equals = item.find('=');
    PROSTASIM_CHECK(equals != std::string::npos, pipeline::InputError,
                    fmt::format("--effects: \"{}\" has no values (expected name=v1[,v2])", item));
    const std::string name = trim(item.substr(0, equals));
    const EffectSpec& spec = find_effect(specs, name);
    std::vector<double> v;
    for (const std::string& number : split(item.substr(equals + 1), ',')) {
      try {
        std::size_t used = 0;
        v.push_back(std::stod(number, &used));
        PROSTASIM_CHECK(used == number.size(), pipeline::InputError, "");
      } catch (const std::exception&) {
        throw pipeline::InputError(fmt::format("--effects: \"{}\" is not a number (effect {})", number, name));
      }
    }
    PROSTASIM_CHECK(v.size() == spec.parameters.size(), pipeline::InputError,
                    fmt::format("--effects: {} takes {} value(s), got {}", name, spec.parameters.size(), v.size()));
    for (std::size_t i = 0; i < v.size(); ++i) check_in_range(spec, i, v[i], "--effects");
    PROSTASIM_CHECK(!values.count(name), pipeline::InputError, fmt::format("--effects: {} given twice", name));
    values[name] = v;
  }
  return values;
}

EffectValues effect_values_from_json(const nlohmann::json& j, const std::vector<EffectSpec>& specs,
                                     const std::string& source) {
  PROSTASIM_CHECK(j.is_object(), pipeline::InputError, fmt::format("{}: effects must be a JSON object", source));
  EffectValues values;
  for (const auto& [name, entry] : j.items()) {
    const EffectSpec& spec = find_effect(specs, name);
    std::vector<double> v(spec.parameters.size());
    for (std::size_t i = 0; i < v.size(); ++i) v[i] = spec.parameters[i].null_value;
    if (entry.is_number()) {
      PROSTASIM_CHECK(v.size() == 1, pipeline::InputError,
                      fmt::format("{}: {} takes {} values", source, name, spec.parameters.size()));
      v[0] = entry.get<double>();
    } else if (entry.is_array()) {
      PROSTASIM_CHECK(entry.size() == v.size(), pipeline::InputError,
                      fmt::format("{}: {} takes {} value(s), got {}", source, name, v.size(), entry.size()));
      for (std::size_t i = 0; i < v.size(); ++i) {
        PROSTASIM_CHECK(entry[i].is_number(), pipeline::InputError, fmt::format("{}: {} values must be numbers", source, name));
        v[i] = entry[i].get<double>();
      }
    } else if (entry.is_object()) {
      for (const auto& [key, value] : entry.items()) {
        std::size_t index = v.size();
        for (std::size_t i = 0; i < v.size(); ++i)
          if (spec.parameters[i].name == key) index = i;
        PROSTASIM_CHECK(index < v.size(), pipeline::InputError,
                        fmt::format("{}: {} has no parameter \"{}\"", source, name, key));
        PROSTASIM_CHECK(value.is_number(), pipeline::InputError, fmt::format("{}: {}.{} must be a number", source, name, key));
        v[index] = value.get<double>();
      }
    } else {
      throw pipeline::InputError(fmt::format("{}: {} must be a number, an array or an object", source, name));
    }
    for (std::size_t i = 0; i < v.size(); ++i) check_in_range(spec, i, v[i], source);
    values[name] = v;
  }
  return values;
}

nlohmann::json effect_values_to_json(const EffectValues& values, const std::vector<EffectSpec>& specs) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [name, v] : values) {
    const EffectSpec& spec = find_effect(specs, name);
    nlohmann::json entry = nlohmann::json::object();
    for (std::size_t i = 0; i < spec.parameters.size() && i < v.size(); ++i) entry[spec.parameters[i].name] = v[i];
    j[name] = entry;
  }
  return j;
}

std::string describe_effect_values(const EffectValues& values, const std::vector<EffectSpec>& specs) {
  if (values.empty()) return "none";
  std::string text;
  for (const auto& [name, v] : values) {
    const EffectSpec& spec = find_effect(specs, name);
    std::string parameters;
    for (std::size_t i = 0; i < spec.parameters.size() && i < v.size(); ++i)
      parameters += fmt::format("{}{} = {:.4g}", parameters.empty() ? "" : ", ", spec.parameters[i].name, v[i]);
    text += fmt::format("{}{} ({})", text.empty() ? "" : "; ", name, parameters);
  }
  return text;
}

double effect_parameter(const EffectValues& values, const std::vector<EffectSpec>& specs,
                        const std::string& effect, std::size_t index) {
  const auto found = values.find(effect);
  if (found != values.end()) return found->second.at(index);
  for (const auto& spec : specs)
    if (spec.name == effect) return spec.parameters.at(index).null_value;
  // An effect this model does not offer is at "no effect"; only its null value is meaningful.
  throw pipeline::InternalError(fmt::format("effect_parameter: unknown effect {}", effect));
}

bool is_null(const EffectValues& values, const std::vector<EffectSpec>& specs) {
  for (const auto& [name, v] : values) {
    const EffectSpec& spec = find_effect(specs, name);
    for (std::size_t i = 0; i < v.size(); ++i) {
      // A relaxation time without relaxed fraction is no effect at all.
      if (name == effect_names::viscoelastic_relaxation && i == 0) continue;
      if (v[i] != spec.parameters[i].null_value) return false;
    }
  }
  return true;
}

std::string structural_key(const EffectValues& values, const std::vector<EffectSpec>& specs) {
  std::string key;
  for (const auto& [name, v] : values) {
    if (name == effect_names::hyperelastic_material || name == effect_names::viscoelastic_relaxation ||
        name == effect_names::bevel_curvature || name == effect_names::shaft_friction)
      continue;
    const EffectSpec& spec = find_effect(specs, name);
    bool at_null = true;
    for (std::size_t i = 0; i < v.size(); ++i) at_null = at_null && v[i] == spec.parameters[i].null_value;
    if (at_null) continue;
    key += name;
    for (double x : v) key += fmt::format(":{:.17g}", x);
    key += ";";
  }
  return key;
}

std::vector<fem::NodeSpring> tangential_boundary_springs(const scenario::ScenarioModel& model, double stiffness_kpa_per_mm) {
  if (stiffness_kpa_per_mm <= 0.0) return {};
  // The same springs prostasim-materials writes for a tangential penalty (model.json "penalty"),
  // so a corrected model file reproduces the fitted effect exactly.
  return fem::boundary_penalty_springs(model.mesh, model.node_set("outer_boundary"), stiffness_kpa_per_mm,
                                  fem::PenaltyDirection::tangential);
}

std::vector<int> interface_tetrahedra(const meshing::TetMesh& mesh, int organ_a, int organ_b) {
  std::vector<char> touches_a(mesh.nodes.size(), 0), touches_b(mesh.nodes.size(), 0);
  for (std::size_t t = 0; t < mesh.tets.size(); ++t)
    for (int n : mesh.tets[t]) {
      if (mesh.tet_organ[t] == organ_a) touches_a[n] = 1;
      if (mesh.tet_organ[t] == organ_b) touches_b[n] = 1;
    }
  std::vector<int> tets;
  for (std::size_t t = 0; t < mesh.tets.size(); ++t) {
    if (mesh.tet_organ[t] != organ_a && mesh.tet_organ[t] != organ_b) continue;
    for (int n : mesh.tets[t])
      if (touches_a[n] && touches_b[n]) {
        tets.push_back(static_cast<int>(t));
        break;
      }
  }
  return tets;
}

scenario::ScenarioModel apply_structural_effects(const scenario::ScenarioModel& base, const EffectValues& values,
                                       const std::vector<EffectSpec>& specs, const InterfacePair& pair) {
  scenario::ScenarioModel model = base;
  for (const auto& [name, v] : values) {
    find_effect(specs, name);  // unknown names are an error, never ignored
    const std::string prefix = effect_names::organ_stiffness_bias_prefix;
    if (name.rfind(prefix, 0) == 0) {
      const int id = organ_id(model.mesh, name.substr(prefix.size()));
      PROSTASIM_CHECK(id >= 0 && model.materials.count(id), pipeline::InputError,
                      fmt::format("{}: the model has no soft organ \"{}\"", model.source, name.substr(prefix.size())));
      model.materials[id].young_modulus_kpa *= v.at(0);
    }
  }
  const double boundary = effect_parameter(values, specs, effect_names::boundary_penalty, 0);
  if (boundary > 0.0) {
    const auto extra = tangential_boundary_springs(base, boundary);
    model.springs.insert(model.springs.end(), extra.begin(), extra.end());
  }
  if (values.count(effect_names::interface_sliding)) {
    const double factor = values.at(effect_names::interface_sliding).at(0);
    if (factor != 1.0) {
      const int a = organ_id(model.mesh, pair.organ_a), b = organ_id(model.mesh, pair.organ_b);
      int next_id = model.mesh.organ_names.empty() ? 1 : model.mesh.organ_names.rbegin()->first + 1;
      std::map<int, int> layer_of;
      for (int organ : {a, b}) {
        layer_of[organ] = next_id;
        model.mesh.organ_names[next_id] = model.mesh.organ_names.at(organ) + "_interface_layer";
        fem::Material layer = model.materials.at(organ);
        layer.young_modulus_kpa *= factor;
        // Nodal-averaged volumetric strain: the layer is the organ's tissue, averaged with it (set
        // only then: a per-element model's layers keep the bytes they had).
        if (model.volumetric == fem::VolumetricStrain::nodal_average && !layer.volumetric_group)
          layer.volumetric_group = organ;
        layer.source = fmt::format("{} x interface_stiffness_factor {}", layer.source, factor);
        model.materials[next_id] = layer;
        ++next_id;
      }
      for (int t : interface_tetrahedra(base.mesh, a, b)) model.mesh.tet_organ[t] = layer_of.at(base.mesh.tet_organ[t]);
    }
  }
  return model;
}

bool all_tissue_linear(const scenario::ScenarioModel& model) {
  for (const auto& [id, material] : model.materials)
    if (material.law.value_or(model.formulation) != fem::ElementFormulation::linear) return false;
  return true;
}

scenario::ScenarioModel with_neo_hookean_tissue(scenario::ScenarioModel model) {
  // Per organ, not only the model-wide element: an organ naming its own (linear) law must change too.
  for (auto& [id, material] : model.materials) material.law = fem::ElementFormulation::neo_hookean;
  model.formulation = fem::ElementFormulation::neo_hookean;
  return model;
}

}  // namespace prostasim::diagnosis
