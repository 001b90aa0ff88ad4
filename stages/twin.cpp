// prostasim-twin: "measured" data from the full forward model with hidden effects and
// instrument noise, in the exchange formats of real measurements, plus a truth file that the
// diagnosis never reads. Two experiments of one tissue: the indentation (markers, guide force)
// and, with --insertion, the needle insertion (ultrasound tip, markers during the insertion).
// Hidden effects act on every experiment they belong to (a boundary penalty on both, the bevel
// curvature on the insertion only).
//   prostasim-twin --model model/model.json --markers phantom/markers.csv --phantom phantom/phantom.json
//                  --effects "boundary_penalty=0.5;bevel_curvature=0.002" --insertion --seed 7 --out-dir measured
// Writes markers.csv (time_s, marker, x_mm, y_mm, z_mm, dx_mm, dy_mm, dz_mm), force.csv
// (time_s, contact_force_mN), with --insertion tip.csv (time_s, depth_mm, x_mm, y_mm, z_mm) and
// insertion_markers.csv, and truth.json (effects, seed, noise, signal-to-noise per effect).
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/diagnosis/insertion_measurements.hpp"
#include "prostasim/diagnosis/twin_case.hpp"
#include "prostasim/diagnosis/twin_measurements.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/stage.hpp"

#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;
using namespace prostasim::diagnosis;

int main(int argc, char** argv) {
  return run_stage("twin", [&] {
    // 1. Options.
    CLI::App app{"Synthetic indentation measurements with hidden effects and instrument noise"};
    TwinCaseOptions c;
    std::string effects_text, effects_file, out_dir;
    unsigned seed = 1;
    bool noise_free = false, insertion = false, skip_indentation = false, insertion_markers = true,
         insertion_force = true;
    add_twin_case_options(app, c);
    app.add_flag("--insertion", insertion, "also simulate the needle insertion: tip.csv, insertion_markers.csv");
    app.add_flag("--skip-indentation", skip_indentation, "the insertion only (implies --insertion)");
    app.add_flag("!--no-insertion-markers", insertion_markers, "no markers during the insertion (tip only)");
    app.add_flag("!--no-insertion-force", insertion_force, "no axial force of the insertion device (needle_force.csv)");
    app.add_option("--effects", effects_text, "hidden effects: \"name=v1[,v2];name2=v\" or a JSON object");
    app.add_option("--effects-file", effects_file, "hidden effects as a JSON file");
    app.add_option("--seed", seed, "noise seed");
    app.add_flag("--noise-free", noise_free, "write the prediction without noise (tests)");
    app.add_option("--out-dir", out_dir, "folder for markers.csv, force.csv, truth.json")->required();
    parse_stage_options(app, argc, argv);
    PROSTASIM_CHECK(effects_text.empty() || effects_file.empty(), UsageError,
                    "give --effects or --effects-file, not both");
    PROSTASIM_CHECK(!c.markers.empty(), UsageError, "--markers is required (the marker positions)");
    insertion = insertion || skip_indentation;

    // 2. Case: model, scenario(s), markers, noise; the hidden effects split by experiment.
    print_step("twin", 2, "Read the model, scenario, markers and instrument noise");
    const auto twin_case = skip_indentation ? nullptr : load_twin_case(c, 0.0);
    const auto insertion_case = insertion ? load_insertion_case(c) : nullptr;
    std::vector<EffectSpec> all_specs;
    auto add_specs = [&](const std::vector<EffectSpec>& specs) {
      for (const auto& s : specs)
        if (std::none_of(all_specs.begin(), all_specs.end(), [&](const auto& a) { return a.name == s.name; }))
          all_specs.push_back(s);
    };
    if (twin_case) add_specs(twin_case->forward->candidates());
    if (insertion_case) add_specs(insertion_case->forward->candidates());
    EffectValues all_hidden;
    if (!effects_file.empty())
      all_hidden = effect_values_from_json(read_json_file(effects_file), all_specs, effects_file);
    else
      all_hidden = parse_effect_values(effects_text, all_specs);
    auto belonging = [&](const std::vector<EffectSpec>& specs) {
      EffectValues v;
      for (const auto& [name, value] : all_hidden)
        if (std::any_of(specs.begin(), specs.end(), [&](const auto& s) { return s.name == name; })) v[name] = value;
      return v;
    };
    print_effective_options("twin", {{"case", twin_case ? twin_case->provenance : nlohmann::json()},
                                     {"insertion_case", insertion_case ? insertion_case->provenance : nlohmann::json()},
                                     {"effects", effect_values_to_json(all_hidden, all_specs)},
                                     {"seed", seed},
                                     {"noise_free", noise_free},
                                     {"insertion_markers", insertion_markers},
                                     {"out_dir", out_dir}});
    const fs::path out(out_dir);
    nlohmann::json truth_json = {
        {"_comment", "Ground truth of the synthetic measurements: never read by prostasim-diagnose."},
        {"effects", effect_values_to_json(all_hidden, all_specs)},
        {"description", describe_effect_values(all_hidden, all_specs)},
        {"seed", seed},
        {"noise_free", noise_free}};
    if (twin_case) {
    TwinCase& twin = *twin_case;
    const EffectValues hidden = belonging(twin.forward->candidates());
    std::cout << fmt::format("model: {} nodes, {} tetrahedra; {} markers; {:.1f} s simulated\n",
                             twin.model.mesh.nodes.size(), twin.model.mesh.tets.size(), twin.markers.size(),
                             twin.forward->settings().duration_s);
    std::cout << "hidden effects: " << describe_effect_values(hidden, twin.forward->candidates()) << "\n";

    // 3. Simulate with the hidden effects, and without them (for the signal-to-noise).
    print_step("twin", 3, "Simulate with and without the hidden effects");
    Stopwatch watch;
    const IndentationPrediction truth = twin.forward->predict(hidden);
    const IndentationPrediction null = twin.forward->predict({});
    std::cout << fmt::format("{} elastic runs in {:.2f} s; final guide force {:.1f} mN\n", twin.forward->elastic_runs(),
                             watch.seconds(), truth.force_mN.back());

    // 4. Sample like the instruments, add noise.
    print_step("twin", 4, "Sample like the instruments and add noise");
    const IndentationMeasurements measured =
        synthesize_measurements(truth, twin.markers, twin.noise, seed, !noise_free);
    nlohmann::json signals = nlohmann::json::object();
    auto report = [&](const std::string& name, const EffectSignal& s) {
      nlohmann::json j = to_json(s);
      // Probability that a one-parameter score test at level 0.01 / candidates notices it.
      const double alpha = 0.01 / static_cast<double>(twin.forward->candidates().size());
      j["detection_probability"] = detection_probability(s.noncentrality, 1, alpha);
      j["detectable"] = j["detection_probability"].get<double>() >= 0.5;
      std::cout << fmt::format(
          "  {:<34} markers: RMS {:.4f} mm = {:.2f} sigma (one final snapshot {:.2f} sigma); force: RMS {:.1f} mN "
          "= {:.1f} sigma; noncentrality {:.1f}, detection probability {:.2f}\n",
          name, s.marker_rms_mm, s.marker_snr, s.final_snapshot_snr, s.force_rms_mN, s.force_snr, s.noncentrality,
          j["detection_probability"].get<double>());
      signals[name] = j;
    };
    std::cout << "signal to noise (signature = prediction with the effect - without it, sampled as measured):\n";
    for (const auto& [name, v] : hidden) report(name, effect_signal(twin.forward->predict({{name, v}}), null, measured, twin.noise));
    if (hidden.size() > 1) report("all hidden effects", effect_signal(truth, null, measured, twin.noise));

    // 5. Write.
    print_step("twin", 5, "Write markers.csv, force.csv");
    fs::create_directories(out);
    measured.write(out / "markers.csv", out / "force.csv");
    truth_json["noise"] = to_json(twin.noise);
    truth_json["signal_to_noise"] = signals;
    truth_json["case"] = twin.provenance;
    truth_json["marker_samples"] = measured.markers.size();
    truth_json["force_samples"] = measured.force.size();
    truth_json["elastic_runs"] = twin.forward->elastic_runs();
    truth_json["unconverged_gauss_seidel_steps"] = twin.forward->unconverged_steps();
    std::cout << fmt::format("wrote {} marker samples and {} force samples to {}\n", measured.markers.size(),
                             measured.force.size(), out.string());
    }

    // 6. The needle insertion: tip and markers, with and without the hidden effects.
    if (insertion_case) {
      print_step("twin", 6, "Simulate the needle insertion and sample the ultrasound tip and the markers");
      InsertionCase& ins = *insertion_case;
      const EffectValues hidden = belonging(ins.forward->candidates());
      std::cout << "hidden effects (insertion): " << describe_effect_values(hidden, ins.forward->candidates()) << "\n";
      Stopwatch watch;
      const InsertionPrediction truth = ins.forward->predict(hidden);
      const InsertionPrediction null = ins.forward->predict({});
      const bool with_markers = insertion_markers && !ins.markers.empty();
      // Its own noise stream: the insertion data do not depend on whether the indentation ran.
      const InsertionMeasurements measured = synthesize_insertion_measurements(
          truth, ins.markers, ins.noise, seed * 2654435761u + 1u, !noise_free, with_markers, insertion_force);
      std::cout << fmt::format("{} runs ({} condensations) in {:.2f} s; final tip ({:.3f}, {:.3f}, {:.3f}) mm at {:.1f} mm\n",
                               ins.forward->runs(), ins.forward->condensations(), watch.seconds(), truth.tip_mm.back().x(),
                               truth.tip_mm.back().y(), truth.tip_mm.back().z(), truth.depth_mm.back());
      nlohmann::json signals = nlohmann::json::object();
      const double alpha = 0.01 / static_cast<double>(ins.forward->candidates().size());
      auto report = [&](const std::string& name, const InsertionSignal& s) {
        nlohmann::json j = to_json(s);
        j["detection_probability"] = detection_probability(s.noncentrality, 1, alpha);
        j["detectable"] = j["detection_probability"].get<double>() >= 0.5;
        std::cout << fmt::format("  {:<34} tip: RMS {:.4f} mm = {:.2f} sigma (max {:.3f} mm); markers: RMS {:.4f} mm = "
                                 "{:.2f} sigma; axial force: RMS {:.1f} mN = {:.2f} sigma; noncentrality {:.1f}, "
                                 "detection probability {:.2f}\n",
                                 name, s.tip_rms_mm, s.tip_snr, s.tip_max_mm, s.marker_rms_mm, s.marker_snr,
                                 s.force_rms_mN, s.force_snr, s.noncentrality, j["detection_probability"].get<double>());
        signals[name] = j;
      };
      std::cout << "insertion signal to noise (prediction with the effect - without it, sampled as measured):\n";
      for (const auto& [name, v] : hidden)
        report(name, insertion_signal(ins.forward->predict({{name, v}}), null, measured, ins.noise));
      if (hidden.size() > 1) report("all hidden effects", insertion_signal(truth, null, measured, ins.noise));
      fs::create_directories(out);
      measured.write(out / "tip.csv", with_markers ? std::optional<fs::path>(out / "insertion_markers.csv") : std::nullopt,
                     insertion_force ? std::optional<fs::path>(out / "needle_force.csv") : std::nullopt);
      truth_json["insertion"] = {{"effects", effect_values_to_json(hidden, ins.forward->candidates())},
                                 {"description", describe_effect_values(hidden, ins.forward->candidates())},
                                 {"noise", to_json(ins.noise)},
                                 {"signal_to_noise", signals},
                                 {"case", ins.provenance},
                                 {"tip_samples", measured.tip.size()},
                                 {"marker_samples", measured.markers.markers.size()},
                                 {"force_samples", measured.force.size()},
                                 {"runs", ins.forward->runs()},
                                 {"unconverged_gauss_seidel_steps", ins.forward->unconverged_steps()}};
      std::cout << fmt::format("wrote {} tip samples{} to {}\n", measured.tip.size(),
                               with_markers ? fmt::format(" and {} marker samples", measured.markers.markers.size()) : "",
                               out.string());
    }
    write_json_atomic(out / "truth.json", truth_json);
  });
}
