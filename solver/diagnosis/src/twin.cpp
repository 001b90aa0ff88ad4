#include "prostasim/diagnosis/twin.hpp"

#include <algorithm>
#include <iostream>
#include <optional>

#include <fmt/format.h>

#include "prostasim/diagnosis/indentation_measurements.hpp"
#include "prostasim/diagnosis/insertion_measurements.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/stage.hpp"

namespace fs = std::filesystem;

namespace prostasim::diagnosis {

void write_indentation_twin(IndentationCase& model_case, const TruthModel& truth_model, const EffectValues& hidden,
                            unsigned seed, bool noise_free, const fs::path& out, nlohmann::json& truth_json) {
  const auto truth_case = truth_model.model ? indentation_case_on(model_case, *truth_model.model) : nullptr;
  IndentationCase& indentation = truth_case ? *truth_case : model_case;
  if (truth_case)
    truth_json["truth"]["marker_embedding_distance_mm_max"] = marker_embedding_distance_mm(
        indentation.model, indentation.markers, indentation.settings.marker_projection_tolerance_mm);
  std::cout << fmt::format("model: {} nodes, {} tetrahedra; {} markers; {:.1f} s simulated\n",
                           indentation.model.mesh.nodes.size(), indentation.model.mesh.tets.size(), indentation.markers.size(),
                           indentation.forward->settings().duration_s);
  std::cout << "hidden effects: " << describe_effect_values(hidden, indentation.forward->candidates()) << "\n";

  // 3. Simulate with the hidden effects, and without them (for the signal-to-noise).
  pipeline::print_step("twin", 3, "Simulate with and without the hidden effects");
  pipeline::Stopwatch watch;
  // A hidden effect the forward model cannot run for this case (a neo-Hookean run whose Newton
  // stalls) is an unavailable effect for this input, said with the element and the time, not an
  // internal failure.
  std::optional<CalculixTruthRun> calculix;
  if (truth_model.calculix) {
    calculix = calculix_indentation_truth(indentation, hidden, *truth_model.calculix);
    truth_json["truth"].update(calculix->record);
  }
  const IndentationPrediction truth = [&] {
    if (calculix) return calculix->prediction;
    try {
      return indentation.forward->predict(hidden);
    } catch (const pipeline::InternalError& e) {
      throw pipeline::InputError(fmt::format(
          "the hidden effects ({}) cannot be simulated for this case: {}. Leave the effect out, or lower "
          "--travel-mm",
          describe_effect_values(hidden, indentation.forward->candidates()), e.what()));
    }
  }();
  const IndentationPrediction null = indentation.forward->predict({});
  std::cout << fmt::format("{} elastic runs in {:.2f} s; final guide force {:.1f} mN\n", indentation.forward->elastic_runs(),
                           watch.seconds(), truth.force_mN.back());

  // 4. Sample like the instruments, add noise.
  pipeline::print_step("twin", 4, "Sample like the instruments and add noise");
  const IndentationMeasurements measured =
      synthesize_indentation_measurements(truth, indentation.markers, indentation.noise, seed, !noise_free);
  nlohmann::json signals = nlohmann::json::object();
  auto report = [&](const std::string& name, const IndentationSignal& s) {
    nlohmann::json j = to_json(s);
    // Probability that a one-parameter score test at level 0.01 / candidates notices it.
    const double alpha = 0.01 / static_cast<double>(indentation.forward->candidates().size());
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
  for (const auto& [name, v] : hidden) report(name, indentation_signal(indentation.forward->predict({{name, v}}), null, measured, indentation.noise));
  if (hidden.size() > 1) report("all hidden effects", indentation_signal(truth, null, measured, indentation.noise));
  // What the diagnosis' own model gets wrong before any effect: the truth's prediction without
  // effects minus the model's, sampled as measured (the model floor of these data).
  // CalculiX: what the diagnosis' model with the true effects gets wrong (the law and the solver).
  if (calculix) {
    const IndentationSignal floor = indentation_signal(truth, indentation.forward->predict(hidden), measured, indentation.noise);
    truth_json["truth"]["model_error_signal"] = to_json(floor);
    std::cout << fmt::format("  CalculiX truth - diagnosis' model with the hidden effects: markers RMS {:.4f} mm = {:.2f} "
                             "sigma; force RMS {:.1f} mN = {:.1f} sigma; noncentrality {:.1f}\n",
                             floor.marker_rms_mm, floor.marker_snr, floor.force_rms_mN, floor.force_snr, floor.noncentrality);
    // A neo-Hookean truth: what the diagnosis' model still misses once it names the law
    // (hyperelastic_material = 1: its own neo-Hookean run, contact-driven, 0.5 s steps).
    const auto& specs = indentation.forward->candidates();
    if (truth_model.calculix->neo_hookean &&
        std::any_of(specs.begin(), specs.end(), [](const auto& e) { return e.name == effect_names::hyperelastic_material; })) {
      EffectValues with_law = hidden;
      with_law[effect_names::hyperelastic_material] = {1.0};
      const IndentationSignal law = indentation_signal(truth, indentation.forward->predict(with_law), measured, indentation.noise);
      truth_json["truth"]["neo_hookean_model_error_signal"] = to_json(law);
      std::cout << fmt::format("  CalculiX truth - diagnosis' model with the hidden effects and hyperelastic_material = 1: "
                               "markers RMS {:.4f} mm = {:.2f} sigma; force RMS {:.1f} mN = {:.1f} sigma\n",
                               law.marker_rms_mm, law.marker_snr, law.force_rms_mN, law.force_snr);
    }
  }
  if (truth_case) {
    const IndentationSignal floor = indentation_signal(null, model_case.forward->predict({}), measured, indentation.noise);
    truth_json["truth"]["discretisation_signal"] = to_json(floor);
    std::cout << fmt::format("  truth's model - diagnosis' model (no effect): markers RMS {:.4f} mm = {:.2f} sigma; force "
                             "RMS {:.1f} mN = {:.1f} sigma; noncentrality {:.1f}\n",
                             floor.marker_rms_mm, floor.marker_snr, floor.force_rms_mN, floor.force_snr, floor.noncentrality);
  }

  // 5. Write.
  pipeline::print_step("twin", 5, "Write markers.csv, force.csv");
  fs::create_directories(out);
  measured.write(out / "markers.csv", out / "force.csv");
  truth_json["noise"] = to_json(indentation.noise);
  truth_json["signal_to_noise"] = signals;
  truth_json["case"] = indentation.provenance;
  truth_json["marker_samples"] = measured.markers.size();
  truth_json["force_samples"] = measured.force.size();
  truth_json["elastic_runs"] = indentation.forward->elastic_runs();
  truth_json["unconverged_gauss_seidel_steps"] = indentation.forward->unconverged_steps();
  std::cout << fmt::format("wrote {} marker samples and {} force samples to {}\n", measured.markers.size(),
                           measured.force.size(), out.string());
}

void write_insertion_twin(InsertionCase& model_case, const TruthModel& truth_model, const EffectValues& hidden, unsigned seed,
                          bool noise_free, bool insertion_markers, bool insertion_force, const fs::path& out,
                          nlohmann::json& truth_json) {
  const auto truth_case = truth_model.model ? insertion_case_on(model_case, *truth_model.model) : nullptr;
  InsertionCase& ins = truth_case ? *truth_case : model_case;
  pipeline::print_step("twin", 6, "Simulate the needle insertion and sample the ultrasound tip and the markers");
  std::cout << "hidden effects (insertion): " << describe_effect_values(hidden, ins.forward->candidates()) << "\n";
  pipeline::Stopwatch watch;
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
  nlohmann::json floor_json;
  if (truth_case) {  // the model floor, as for the indentation
    const InsertionSignal floor = insertion_signal(null, model_case.forward->predict({}), measured, ins.noise);
    floor_json = to_json(floor);
    std::cout << fmt::format("  truth's model - diagnosis' model (no effect): tip RMS {:.4f} mm = {:.2f} sigma; axial "
                             "force RMS {:.1f} mN = {:.2f} sigma; noncentrality {:.1f}\n",
                             floor.tip_rms_mm, floor.tip_snr, floor.force_rms_mN, floor.force_snr, floor.noncentrality);
  }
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
  if (truth_case) truth_json["truth"]["insertion_discretisation_signal"] = floor_json;
  std::cout << fmt::format("wrote {} tip samples{} to {}\n", measured.tip.size(),
                           with_markers ? fmt::format(" and {} marker samples", measured.markers.markers.size()) : "",
                           out.string());
}

}  // namespace prostasim::diagnosis
