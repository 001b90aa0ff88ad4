// prostasim-twin: "measured" data from the full forward model with hidden effects and
// instrument noise, in the exchange formats of real measurements, plus a truth file that the
// diagnosis never reads. Two experiments of one tissue: the indentation (markers, guide force)
// and, with --insertion, the needle insertion (ultrasound tip, markers during the insertion).
// Hidden effects act on every experiment they belong to (a boundary penalty on both, the bevel
// curvature on the insertion only). --truth fine-mesh makes the data on the segmentation meshed
// again, finer and with another seed, --truth calculix by CalculiX (neo-Hookean or linear)
// on the model's mesh, instead of by the diagnosis' own model.
//   prostasim-twin --model model/model.json --markers phantom/markers.csv --phantom phantom/phantom.json
//                  --effects "boundary_penalty=0.5;bevel_curvature=0.002" --insertion --seed 7 --out-dir measured
// Writes markers.csv (time_s, marker, x_mm, y_mm, z_mm, dx_mm, dy_mm, dz_mm), force.csv
// (time_s, contact_force_mN), with --insertion tip.csv (time_s, depth_mm, x_mm, y_mm, z_mm) and
// insertion_markers.csv, and truth.json (effects, seed, noise, signal-to-noise per effect); for
// 3D Slicer markers.mrk.json and (--insertion) tip.mrk.json.
#include <algorithm>
#include <filesystem>

#include <CLI/CLI.hpp>

#include "prostasim/diagnosis/effect_library.hpp"
#include "prostasim/diagnosis/experiment_case.hpp"
#include "prostasim/diagnosis/measured_markups.hpp"
#include "prostasim/diagnosis/twin.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/stage.hpp"

#include "experiment_case_options.hpp"
#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;
using namespace prostasim::diagnosis;

int main(int argc, char** argv) {
  return pipeline::run_stage("twin", [&] {
    // 1. Options.
    CLI::App app{"Synthetic indentation measurements with hidden effects and instrument noise"};
    ExperimentCaseOptions c;
    std::string effects_text, effects_file, out_dir;
    unsigned seed = 1;
    bool noise_free = false, insertion = false, skip_indentation = false, insertion_markers = true,
         insertion_force = true;
    stages::add_experiment_case_options(app, c);
    TruthOptions truth_options;
    stages::add_truth_options(app, truth_options);
    app.add_flag("--insertion", insertion, "also simulate the needle insertion: tip.csv, insertion_markers.csv");
    app.add_flag("--skip-indentation", skip_indentation, "the insertion only (implies --insertion)");
    app.add_flag("!--no-insertion-markers", insertion_markers, "no markers during the insertion (tip only)");
    app.add_flag("!--no-insertion-force", insertion_force, "no axial force of the insertion device (needle_force.csv)");
    app.add_option("--effects", effects_text, "hidden effects: \"name=v1[,v2];name2=v\" or a JSON object");
    app.add_option("--effects-file", effects_file, "hidden effects as a JSON file");
    app.add_option("--seed", seed, "noise seed");
    app.add_flag("--noise-free", noise_free, "write the prediction without noise (tests)");
    app.add_option("--out-dir", out_dir, "folder for markers.csv, force.csv, truth.json")->required();
    stages::parse_stage_options(app, argc, argv);
    PROSTASIM_CHECK(effects_text.empty() || effects_file.empty(), pipeline::UsageError,
                    "give --effects or --effects-file, not both");
    PROSTASIM_CHECK(!c.markers.empty(), pipeline::UsageError, "--markers is required (the marker positions)");
    insertion = insertion || skip_indentation;
    PROSTASIM_CHECK(!insertion || truth_options.kind != "calculix", pipeline::UsageError,
                    "--truth calculix makes the indentation only; leave out --insertion");

    // 2. Case: model, scenario(s), markers, noise; the hidden effects split by experiment.
    pipeline::print_step("twin", 2, "Read the model, scenario, markers and instrument noise");
    const auto indentation_case = skip_indentation ? nullptr : load_indentation_case(c, 0.0);
    const auto insertion_case = insertion ? load_insertion_case(c) : nullptr;
    std::vector<EffectSpec> all_specs;
    auto add_specs = [&](const std::vector<EffectSpec>& specs) {
      for (const auto& s : specs)
        if (std::none_of(all_specs.begin(), all_specs.end(), [&](const auto& a) { return a.name == s.name; }))
          all_specs.push_back(s);
    };
    if (indentation_case) add_specs(indentation_case->forward->candidates());
    if (insertion_case) add_specs(insertion_case->forward->candidates());
    EffectValues all_hidden;
    if (!effects_file.empty())
      all_hidden = effect_values_from_json(pipeline::read_json_file(effects_file), all_specs, effects_file);
    else
      all_hidden = parse_effect_values(effects_text, all_specs);
    auto belonging = [&](const std::vector<EffectSpec>& specs) {
      EffectValues v;
      for (const auto& [name, value] : all_hidden)
        if (std::any_of(specs.begin(), specs.end(), [&](const auto& s) { return s.name == name; })) v[name] = value;
      return v;
    };
    pipeline::print_effective_options("twin", {{"case", indentation_case ? indentation_case->provenance : nlohmann::json()},
                                     {"insertion_case", insertion_case ? insertion_case->provenance : nlohmann::json()},
                                     {"effects", effect_values_to_json(all_hidden, all_specs)},
                                     {"seed", seed},
                                     {"noise_free", noise_free},
                                     {"insertion_markers", insertion_markers},
                                     {"truth", truth_options.kind},
                                     {"out_dir", out_dir}});
    const fs::path out(out_dir);
    const TruthModel truth = make_truth_model(truth_options, c.model, out);
    nlohmann::json truth_json = {
        {"_comment", "Ground truth of the synthetic measurements: never read by prostasim-diagnose."},
        {"effects", effect_values_to_json(all_hidden, all_specs)},
        {"description", describe_effect_values(all_hidden, all_specs)},
        {"seed", seed},
        {"noise_free", noise_free},
        {"truth", truth.record}};
    if (indentation_case)
      write_indentation_twin(*indentation_case, truth, belonging(indentation_case->forward->candidates()), seed,
                             noise_free, out, truth_json);

    // 6. The needle insertion: tip and markers, with and without the hidden effects.
    if (insertion_case)
      write_insertion_twin(*insertion_case, truth, belonging(insertion_case->forward->candidates()), seed, noise_free,
                           insertion_markers, insertion_force, out, truth_json);
    pipeline::write_json_atomic(out / "truth.json", truth_json);

    // 7. For 3D Slicer: the measured markers (start, end) and tip, read back from the files.
    if (indentation_case) write_measured_marker_markups(out / "markers.csv", out / "markers.mrk.json");
    if (insertion_case) write_measured_tip_markups(out / "tip.csv", out / "tip.mrk.json");
  });
}
