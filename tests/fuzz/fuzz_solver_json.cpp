// The solver's JSON readers on arbitrary bytes: the model file (model.json), the scenario file
// (data/scenarios/*.json) and the hidden-effects file (prostasim-twin --effects-file).
#include "fuzz_support.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/diagnosis/effect_library.hpp"
#include "prostasim/fem/model.hpp"
#include "prostasim/scenario/scenario_config.hpp"

namespace {
// Two effects shaped like the library's (one and two parameters), so the effects reader sees
// names, counts, ranges and parameter names to check.
const std::vector<prostasim::diagnosis::EffectSpec>& effect_specs() {
  static const std::vector<prostasim::diagnosis::EffectSpec> specs = [] {
    prostasim::diagnosis::EffectSpec penalty;
    penalty.name = prostasim::diagnosis::effect_names::boundary_penalty;
    penalty.parameters.push_back({"boundary_stiffness_kpa_per_mm", 0.0, 0.0, 10.0, 1e-3, "", 1.0});
    prostasim::diagnosis::EffectSpec bevel;
    bevel.name = prostasim::diagnosis::effect_names::bevel_curvature;
    bevel.parameters.push_back({"curvature_per_mm", 0.0, -0.01, 0.01, 1e-5, "", 0.002});
    bevel.parameters.push_back({"onset_depth_mm", 0.0, 0.0, 100.0, 0.1, "", 10.0});
    return std::vector<prostasim::diagnosis::EffectSpec>{penalty, bevel};
  }();
  return specs;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace prostasim;
  using namespace prostasim::fem;
  using namespace prostasim::scenario;
  using namespace prostasim::diagnosis;
  nlohmann::json json;
  try {
    json = pipeline::read_json_file(fuzz::write_input("input.json", data, size));
  } catch (const pipeline::InputError&) {
    return 0;
  }
  try {
    (void)model_from_json(json, "model.json");
  } catch (const pipeline::InputError&) {
  }
  try {
    (void)scenario_settings_from_json(json, "scenario.json");
  } catch (const pipeline::InputError&) {
  }
  try {
    (void)effect_values_from_json(json, effect_specs(), "effects.json");
  } catch (const pipeline::InputError&) {
  }
  return 0;
}
