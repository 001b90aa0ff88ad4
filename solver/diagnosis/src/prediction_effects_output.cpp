#include "prostasim/diagnosis/prediction_effects_output.hpp"

#include <iostream>

#include <fmt/format.h>

#include "prostasim/diagnosis/effect_library.hpp"
#include "prostasim/diagnosis/effect_relaxation.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/stage.hpp"

namespace fs = std::filesystem;

namespace prostasim::diagnosis {
namespace {

double parameter(const nlohmann::json& effect, const std::string& effect_name, const std::string& name,
                 const std::string& source) {
  PROSTASIM_CHECK(effect.is_object() && effect.contains(name) && effect.at(name).is_number(), pipeline::InputError,
                  fmt::format("{}: prediction_effects.{} needs a number \"{}\"", source, effect_name, name));
  return effect.at(name).get<double>();
}

void relax_force_columns(const fs::path& force_csv, double tau_s, double fraction) {
  const pipeline::CsvTable table = pipeline::CsvTable::read(force_csv);
  table.require_columns({"time_s", "contact_force_mN", "contact_force_along_travel_mN"});
  std::vector<double> time{0.0}, force{0.0}, along{0.0};
  for (std::size_t r = 0; r < table.row_count(); ++r) {
    const double t = table.number(r, "time_s");
    if (r == 0 && t <= 0.0) time.clear(), force.clear(), along.clear();
    time.push_back(t);
    force.push_back(table.number(r, "contact_force_mN"));
    along.push_back(table.number(r, "contact_force_along_travel_mN"));
  }
  const std::vector<double> relaxed = relax_force(time, force, tau_s, fraction);
  const std::vector<double> relaxed_along = relax_force(time, along, tau_s, fraction);
  const std::size_t offset = time.size() - table.row_count();

  std::vector<std::string> columns;
  for (const auto& c : table.columns())
    if (c != "contact_force_relaxed_mN" && c != "contact_force_along_travel_relaxed_mN") columns.push_back(c);
  std::vector<std::string> out_columns = columns;
  out_columns.push_back("contact_force_relaxed_mN");
  out_columns.push_back("contact_force_along_travel_relaxed_mN");
  pipeline::CsvTable out(out_columns);
  for (std::size_t r = 0; r < table.row_count(); ++r) {
    std::vector<std::string> cells;
    for (const auto& c : columns) cells.push_back(table.text(r, c));
    cells.push_back(pipeline::format_number(relaxed[r + offset]));
    cells.push_back(pipeline::format_number(relaxed_along[r + offset]));
    out.add_row(std::move(cells));
  }
  out.write(force_csv);
}

}  // namespace

PredictionEffectsReport apply_prediction_effects(const nlohmann::json& prediction_effects,
                                                 const std::string& model_source, const fs::path& force_csv) {
  PredictionEffectsReport report;
  if (prediction_effects.is_null()) return report;
  PROSTASIM_CHECK(prediction_effects.is_object(), pipeline::InputError,
                  model_source + ": prediction_effects must be an object of effects");
  for (const auto& [name, effect] : prediction_effects.items()) {
    if (name == effect_names::viscoelastic_relaxation) {
      const double tau = parameter(effect, name, "relaxation_time_s", model_source);
      const double g = parameter(effect, name, "relaxed_fraction", model_source);
      PROSTASIM_CHECK(tau > 0.0 && g >= 0.0 && g < 1.0, pipeline::InputError,
                      fmt::format("{}: prediction_effects.{}: relaxation_time_s must be > 0 and relaxed_fraction "
                                  "in [0, 1) (got {} s, {})",
                                  model_source, name, tau, g));
      if (!fs::exists(force_csv)) {
        report.warnings.push_back(fmt::format("{} (tau {} s, g {}) not applied: the run has no guide force",
                                              name, tau, g));
        continue;
      }
      relax_force_columns(force_csv, tau, g);
      report.applied[name] = effect;
    } else if (name == effect_names::hyperelastic_material) {
      const double blend = parameter(effect, name, "neo_hookean_blend", model_source);
      if (blend != 0.0)
        report.warnings.push_back(fmt::format(
            "{} (neo_hookean_blend {}) not applied to this run: rerun with --formulation neo_hookean "
            "--mode dynamic for the neo-Hookean model (blend 1)",
            name, blend));
    } else {
      report.warnings.push_back(fmt::format("prediction effect {} is unknown to prostasim-simulate; ignored", name));
    }
  }
  return report;
}

void apply_model_prediction_effects(const std::filesystem::path& model_path, const std::filesystem::path& force_csv,
                                    nlohmann::json& summary) {
  const nlohmann::json model_json = pipeline::read_json_file(model_path);
  if (!model_json.contains("prediction_effects") || model_json.at("prediction_effects").empty()) return;
  pipeline::print_step("simulate", 4, "Apply the model's prediction effects");
  const PredictionEffectsReport effects =
      apply_prediction_effects(model_json.at("prediction_effects"), model_path.string(), force_csv);
  summary["prediction_effects"] = {{"applied", effects.applied}, {"warnings", effects.warnings}};
  for (const auto& w : effects.warnings) summary["warnings"].push_back(w);
  for (const auto& [name, values] : effects.applied.items())
    std::cout << fmt::format("applied {} {} to force.csv (relaxed columns)\n", name, values.dump());
}

}  // namespace prostasim::diagnosis
