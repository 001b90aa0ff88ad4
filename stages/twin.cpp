// prostasim-twin: "measured" indentation data from the full forward model with hidden effects and
// instrument noise, in the exchange formats of real measurements, plus a truth file that the
// diagnosis never reads.
//   prostasim-twin --model model/model.json --markers phantom/markers.csv --phantom phantom/phantom.json
//                  --effects "boundary_penalty=0.5" --seed 7 --out-dir measured
// Writes markers.csv (time_s, marker, x_mm, y_mm, z_mm, dx_mm, dy_mm, dz_mm), force.csv
// (time_s, contact_force_mN) and truth.json (effects, seed, noise, signal-to-noise per effect).
#include <filesystem>
#include <fstream>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "prostasim/solver/twin_case.hpp"
#include "prostasim/solver/twin_measurements.hpp"

#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;

int main(int argc, char** argv) {
  return run_stage("twin", [&] {
    // 1. Options.
    CLI::App app{"Synthetic indentation measurements with hidden effects and instrument noise"};
    TwinCaseOptions c;
    std::string effects_text, effects_file, out_dir;
    unsigned seed = 1;
    bool noise_free = false;
    add_twin_case_options(app, c);
    app.add_option("--effects", effects_text, "hidden effects: \"name=v1[,v2];name2=v\" or a JSON object");
    app.add_option("--effects-file", effects_file, "hidden effects as a JSON file");
    app.add_option("--seed", seed, "noise seed");
    app.add_flag("--noise-free", noise_free, "write the prediction without noise (tests)");
    app.add_option("--out-dir", out_dir, "folder for markers.csv, force.csv, truth.json")->required();
    parse_stage_options(app, argc, argv);
    PROSTASIM_CHECK(effects_text.empty() || effects_file.empty(), UsageError,
                    "give --effects or --effects-file, not both");
    PROSTASIM_CHECK(!c.markers.empty(), UsageError, "--markers is required (the marker positions)");

    // 2. Case: model, scenario, markers, noise.
    print_step("twin", 2, "Read the model, scenario, markers and instrument noise");
    const auto twin_case = load_twin_case(c, 0.0);
    TwinCase& twin = *twin_case;
    EffectValues hidden;
    if (!effects_file.empty())
      hidden = effect_values_from_json(read_json_file(effects_file), twin.forward->candidates(), effects_file);
    else
      hidden = parse_effect_values(effects_text, twin.forward->candidates());
    print_effective_options("twin", {{"case", twin.provenance},
                                     {"effects", effect_values_to_json(hidden, twin.forward->candidates())},
                                     {"seed", seed},
                                     {"noise_free", noise_free},
                                     {"out_dir", out_dir}});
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
    print_step("twin", 5, "Write markers.csv, force.csv and truth.json");
    const fs::path out(out_dir);
    fs::create_directories(out);
    measured.write(out / "markers.csv", out / "force.csv");
    nlohmann::json truth_json = {
        {"_comment", "Ground truth of the synthetic measurements: never read by prostasim-diagnose."},
        {"effects", effect_values_to_json(hidden, twin.forward->candidates())},
        {"description", describe_effect_values(hidden, twin.forward->candidates())},
        {"seed", seed},
        {"noise_free", noise_free},
        {"noise", to_json(twin.noise)},
        {"signal_to_noise", signals},
        {"case", twin.provenance},
        {"marker_samples", measured.markers.size()},
        {"force_samples", measured.force.size()},
        {"elastic_runs", twin.forward->elastic_runs()},
        {"unconverged_gauss_seidel_steps", twin.forward->unconverged_steps()}};
    write_json_atomic(out / "truth.json", truth_json);
    std::cout << fmt::format("wrote {} marker samples and {} force samples to {}\n", measured.markers.size(),
                             measured.force.size(), out.string());
  });
}
