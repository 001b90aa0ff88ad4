#include "prostasim/diagnosis/effect_model_file.hpp"

#include <fmt/format.h>

#include "prostasim/fem/model.hpp"
#include "prostasim/meshing/mesh_io.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace fs = std::filesystem;

namespace prostasim::diagnosis {

CorrectedModelFiles write_corrected_model(const fs::path& base_model_path, const scenario::ScenarioModel& base,
                                          const EffectValues& values, const std::vector<EffectSpec>& specs,
                                          const InterfacePair& pair, const fs::path& out_dir) {
  CorrectedModelFiles files;
  fem::Model m = fem::read_model(base_model_path);
  const fs::path folder = fs::absolute(base_model_path).parent_path();
  files.mesh = m.mesh.is_absolute() ? m.mesh : folder / m.mesh;
  if (!m.node_sets.empty() && !m.node_sets.is_absolute()) m.node_sets = folder / m.node_sets;
  m.mesh = files.mesh;
  EffectValues prediction;
  const std::string prefix = effect_names::organ_stiffness_bias_prefix;
  for (const auto& [name, v] : values) {
    if (name.rfind(prefix, 0) == 0) {
      const std::string organ = name.substr(prefix.size());
      for (auto& o : m.organs)
        if (o.name == organ && !o.rigid) {
          o.material.young_modulus_kpa *= v.at(0);
          o.material.source = fmt::format("{} x {:.4g} (prostasim-diagnose)", o.material.source, v.at(0));
          files.notes.push_back(fmt::format("{}: Young's modulus x {:.4g} -> {:.4g} kPa", organ, v.at(0),
                                            o.material.young_modulus_kpa));
        }
    } else if (name == effect_names::boundary_penalty) {
      const bool compatible = !m.penalty.enabled || (m.penalty.direction == fem::PenaltyDirection::tangential &&
                                                     m.penalty.node_set == "outer_boundary");
      if (compatible) {
        const double existing = m.penalty.enabled ? m.penalty.stiffness_per_area_kpa_per_mm : 0.0;
        m.penalty.enabled = true;
        m.penalty.node_set = "outer_boundary";
        m.penalty.direction = fem::PenaltyDirection::tangential;
        m.penalty.stiffness_per_area_kpa_per_mm = existing + v.at(0);
        files.notes.push_back(fmt::format("penalty: tangential springs on outer_boundary, {:.4g} kPa/mm",
                                          m.penalty.stiffness_per_area_kpa_per_mm));
      } else {
        throw pipeline::InputError(fmt::format("{}: the model's penalty ({} on {}) cannot also hold a tangential "
                                     "outer-boundary penalty",
                                     base_model_path.string(), to_string(m.penalty.direction), m.penalty.node_set));
      }
    } else if (name == effect_names::hyperelastic_material || name == effect_names::viscoelastic_relaxation) {
      prediction[name] = v;
    }
  }
  if (values.count(effect_names::interface_sliding) && values.at(effect_names::interface_sliding).at(0) != 1.0) {
    // The relabelled mesh and the layer materials exactly as the forward model builds them.
    EffectValues structural = values;
    structural.erase(effect_names::hyperelastic_material);
    structural.erase(effect_names::viscoelastic_relaxation);
    const scenario::ScenarioModel applied = apply_structural_effects(base, structural, specs, pair);
    files.mesh = out_dir / "mesh_corrected.msh";
    meshing::write_mesh_msh(files.mesh, applied.mesh);
    m.mesh = fs::absolute(files.mesh);
    for (const auto& [id, name] : applied.mesh.organ_names) {
      if (m.find_organ(id)) continue;
      fem::OrganModel organ;
      organ.id = id;
      organ.name = name;
      organ.material = applied.materials.at(id);
      m.organs.push_back(organ);
      files.notes.push_back(fmt::format("{}: new organ {} ({:.4g} kPa) in {}", name, id,
                                        organ.material.young_modulus_kpa, files.mesh.filename().string()));
    }
  }
  m.extra["prediction_effects"] = effect_values_to_json(prediction, specs);
  m.extra["diagnosis"] = {{"source_model", fs::absolute(base_model_path).string()},
                          {"effects", effect_values_to_json(values, specs)},
                          {"description", describe_effect_values(values, specs)},
                          {"note",
                           "written by prostasim-diagnose; prediction_effects (force relaxation, neo-Hookean "
                           "blend) act on predictions and are applied by prostasim-twin/-diagnose"}};
  for (const auto& [name, v] : prediction) files.notes.push_back(describe_effect_values({{name, v}}, specs) + " -> prediction_effects");
  files.model = out_dir / "model_corrected.json";
  fem::write_model(files.model, m);
  return files;
}

EffectValues prediction_effects_of(const fs::path& model_path, const std::vector<EffectSpec>& specs) {
  const nlohmann::json j = pipeline::read_json_file(model_path);
  if (!j.contains("prediction_effects")) return {};
  return effect_values_from_json(j.at("prediction_effects"), specs, model_path.string() + " prediction_effects");
}

}  // namespace prostasim::diagnosis
