// prostasim-diagnose: where simulation and measurement disagree, which physical effect explains
// it, the corrected model, and the proof that the gap shrinks. One experiment per run:
//   indentation: prostasim-diagnose --model model/model.json --phantom phantom/phantom.json
//                      --measured-markers measured/markers.csv --measured-force measured/force.csv
//                      --out-dir diagnosis
//   insertion:   prostasim-diagnose --model model/model.json --phantom phantom/phantom.json
//                      --markers phantom/markers.csv --measured-tip measured/tip.csv
//                      [--measured-insertion-markers measured/insertion_markers.csv]
//                      [--measured-insertion-force measured/needle_force.csv] --out-dir diagnosis
// Writes diagnosis.json, diagnosis.txt (the story), model_corrected.json (+ mesh_corrected.msh when
// the interface effect is added; + scenario_corrected.json for the needle effects of the
// insertion), before/after figures. The input model is never modified; on bad input nothing is
// written.
#include <filesystem>
#include <iostream>
#include <sstream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/diagnosis/effect_model_file.hpp"
#include "prostasim/diagnosis/insertion_measurements.hpp"
#include "prostasim/diagnosis/insertion_report.hpp"
#include "prostasim/diagnosis/residual_analysis.hpp"
#include "prostasim/diagnosis/twin_case.hpp"
#include "prostasim/diagnosis/twin_report.hpp"
#include "prostasim/fem/model.hpp"
#include "prostasim/meshing/mesh_io.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/stage.hpp"

#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;
using namespace prostasim::contact;
using namespace prostasim::diagnosis;

namespace {

// The measured markers' definitions: from --markers (only those measured; unknown ids named) or
// from the positions in the measured file.
std::vector<MarkerDefinition> measured_marker_definitions(const IndentationMeasurements& measured,
                                                          const std::string& markers_file,
                                                          const std::string& measured_file) {
  if (markers_file.empty()) return measured.marker_definitions();
  std::vector<MarkerDefinition> defined = read_marker_definitions(markers_file);
  std::vector<MarkerDefinition> used;
  std::string missing;
  for (int id : measured.marker_ids()) {
    const auto it = std::find_if(defined.begin(), defined.end(), [&](const auto& d) { return d.id == id; });
    if (it == defined.end()) missing += (missing.empty() ? "" : ", ") + std::to_string(id);
    else used.push_back(*it);
  }
  PROSTASIM_CHECK(missing.empty(), InputError,
                  fmt::format("{}: measured markers {} are not among the model's markers ({})", measured_file, missing,
                              markers_file));
  return used;
}

struct InsertionInputs {
  TwinCaseOptions case_options;
  std::string measured_tip, measured_markers, measured_force, out_dir;
  DiagnosisOptions options;
  bool figures = true;
};

// The insertion experiment: ultrasound tip (and markers during the insertion).
void diagnose_insertion(InsertionInputs in) {
  Stopwatch wall;
  const TwinCaseOptions& c = in.case_options;
  const fs::path out(in.out_dir);

  // 2. Measured data, model, scenario (everything is checked before anything is written).
  print_step("diagnose", 2, "Read the measured tip (and markers), the model and the insertion scenario");
  const InsertionMeasurements measured = InsertionMeasurements::read(
      in.measured_tip, in.measured_markers.empty() ? std::nullopt : std::optional<fs::path>(in.measured_markers),
      in.measured_force.empty() ? std::nullopt : std::optional<fs::path>(in.measured_force));
  std::vector<MarkerDefinition> markers;
  if (measured.has_markers())
    markers = measured_marker_definitions(measured.markers, c.markers, in.measured_markers);
  const auto insertion_case = load_insertion_case(c, markers);
  InsertionCase& ins = *insertion_case;
  const InsertionPrediction before = ins.forward->predict({});
  check_insertion_measurements(measured, before);
  const Observations observations = make_insertion_observations(measured, ins.noise);
  print_effective_options("diagnose", {{"experiment", "insertion"},
                                       {"case", ins.provenance},
                                       {"measured_tip", in.measured_tip},
                                       {"measured_insertion_markers", in.measured_markers},
                                       {"measured_insertion_force", in.measured_force},
                                       {"out_dir", in.out_dir},
                                       {"significance", in.options.significance},
                                       {"max_rounds", in.options.max_rounds},
                                       {"fits_per_round", in.options.fits_per_round},
                                       {"held_out", "fit_prefix_predict_rest"},
                                       {"prefix_fraction", in.options.prefix_fraction},
                                       {"figures", in.figures}});
  std::cout << fmt::format("{} tip samples, {} marker samples, {} force samples; {} candidate effects\n",
                           measured.tip.size(), measured.markers.markers.size(), measured.force.size(),
                           ins.forward->candidates().size());

  // 3. Residual analysis of the model as it is.
  print_step("diagnose", 3, "Residual analysis: where and how the simulated and the measured tip disagree");
  const Eigen::Vector3d axis = ins.settings.needle.axis.value_or(ins.settings.guide.travel_direction).normalized();
  const InsertionResidualAnalysis residual_before =
      analyse_insertion_residuals(measured, before, ins.noise, axis, ins.settings.needle.bevel_side);
  for (const auto& line : residual_before.findings) std::cout << "  " << line << "\n";

  // 4. Screen, fit, choose; fit the first part of the insertion and predict the rest.
  print_step("diagnose", 4, "Name the effect: screen, fit, held-out prediction, information criteria");
  DiagnosisOptions options = in.options;
  options.held_out = HeldOutScheme::fit_prefix_predict_rest;
  options.progress = [](const std::string& line) { std::cout << line << std::endl; };
  const ForwardModel forward = [&](const EffectValues& v) {
    return predicted_insertion_observations(ins.forward->predict(v), measured);
  };
  const DiagnosisResult result = diagnose(forward, observations, ins.forward->candidates(), options);
  std::cout << result.conclusion << "\n";

  // 5. The corrected model and scenario, rerun from their files.
  print_step("diagnose", 5, "Write the corrected model and scenario and rerun them");
  fs::create_directories(out);
  const CorrectedModelFiles files = write_corrected_model(c.model, ins.model, result.final_values,
                                                          ins.forward->candidates(), ins.forward->options().interface_pair, out);
  const fs::path scenario = write_corrected_scenario(ins.scenario_file, result.final_values, ins.forward->candidates(),
                                                     out / "scenario_corrected.json");
  TwinCaseOptions rerun_options = c;
  rerun_options.model = files.model.string();
  rerun_options.insertion_scenario_file = scenario.string();
  const auto rerun_case = load_insertion_case(rerun_options, markers);
  const InsertionPrediction after = rerun_case->forward->predict({});
  const InsertionPrediction in_memory = ins.forward->predict(result.final_values);
  const InsertionSignal mismatch = insertion_signal(after, in_memory, measured, ins.noise);
  const InsertionResidualAnalysis residual_after =
      analyse_insertion_residuals(measured, after, ins.noise, axis, ins.settings.needle.bevel_side);
  std::cout << fmt::format("rerun of {} with {}: differs from the fitted prediction by {:.2e} mm (tip), {:.2e} mm "
                           "(markers)\n",
                           files.model.string(), scenario.string(), mismatch.tip_rms_mm, mismatch.marker_rms_mm);
  for (const auto& line : residual_after.findings) std::cout << "  after: " << line << "\n";

  // 6. Report.
  print_step("diagnose", 6, "Write diagnosis.json, diagnosis.txt and figures");
  std::vector<std::string> written = {files.model.string(), scenario.string()};
  for (const auto& note : files.notes) written.push_back("  " + note);
  InsertionReportInputs report_inputs{measured, result, ins.forward->candidates(), residual_before, residual_after,
                                      written};
  nlohmann::json report = insertion_report_json(report_inputs);
  report["rerun_mismatch"] = to_json(mismatch);
  report["inputs"] = ins.provenance;
  report["inputs"]["measured_tip"] = in.measured_tip;
  report["inputs"]["measured_insertion_markers"] = in.measured_markers;
  report["inputs"]["measured_insertion_force"] = in.measured_force;
  report["runs"] = ins.forward->runs();
  report["condensations"] = ins.forward->condensations();
  report["run_seconds"] = ins.forward->run_seconds();
  report["unconverged_gauss_seidel_steps"] = ins.forward->unconverged_steps();
  report["wall_s"] = wall.seconds();
  if (in.figures) {
    const fs::path staged = out / ".diagnosis_for_plot.json";
    write_json_atomic(staged, report);
    run_python_script("plots/plot_insertion_diagnosis.py", {staged.string(), out.string()});
    fs::remove(staged);
    report["figures"] = {"diagnosis_tip.png"};
  }
  const std::string story = insertion_story(report_inputs);
  write_text_atomic(out / "diagnosis.txt", story);
  write_json_atomic(out / "diagnosis.json", report);
  std::cout << story;
  std::cout << fmt::format("wrote {} in {:.1f} s ({} runs, {} condensations), peak {:.0f} MiB\n", out.string(),
                           wall.seconds(), ins.forward->runs(), ins.forward->condensations(), peak_memory_mib());
}

}  // namespace

int main(int argc, char** argv) {
  return run_stage("diagnose", [&] {
    Stopwatch wall;
    // 1. Options.
    CLI::App app{"Name the effect that explains a simulation-measurement gap, correct the model, prove it"};
    TwinCaseOptions c;
    std::string measured_markers, measured_force, out_dir;
    DiagnosisOptions options;
    bool figures = true;
    add_twin_case_options(app, c);
    std::string measured_tip, measured_insertion_markers, measured_insertion_force;
    app.add_option("--measured-markers", measured_markers,
                   "indentation: measured markers.csv (time_s, marker, [x_mm..], dx_mm..)");
    app.add_option("--measured-force", measured_force, "indentation: measured force.csv (time_s, contact_force_mN)");
    app.add_option("--measured-tip", measured_tip,
                   "insertion: measured tip.csv (time_s, depth_mm, x_mm, y_mm, z_mm), ultrasound");
    app.add_option("--measured-insertion-markers", measured_insertion_markers,
                   "insertion: markers tracked during the insertion (markers.csv format)");
    app.add_option("--measured-insertion-force", measured_insertion_force,
                   "insertion: axial force of the insertion device (time_s, axial_force_mN)");
    app.add_option("--prefix-fraction", options.prefix_fraction,
                   "insertion: share of the insertion (in time) fitted when predicting the rest");
    app.add_option("--out-dir", out_dir, "folder for diagnosis.json/.txt, model_corrected.json, figures")->required();
    app.add_option("--significance", options.significance, "family-wise level of the tests");
    app.add_option("--max-rounds", options.max_rounds, "effects added at most");
    app.add_option("--fits-per-round", options.fits_per_round, "screened candidates fitted per round");
    app.add_flag("!--no-figures", figures, "skip the matplotlib figures");
    parse_stage_options(app, argc, argv);
    PROSTASIM_CHECK(options.significance > 0 && options.significance < 0.5, UsageError,
                    "--significance must lie in (0, 0.5)");
    PROSTASIM_CHECK(options.max_rounds >= 1 && options.fits_per_round >= 1, UsageError,
                    "--max-rounds and --fits-per-round must be at least 1");
    const fs::path out(out_dir);
    PROSTASIM_CHECK(fs::weakly_canonical(out / "model_corrected.json") != fs::weakly_canonical(c.model), UsageError,
                    "--out-dir would overwrite the input model");
    const bool insertion = !measured_tip.empty();
    PROSTASIM_CHECK(insertion != !measured_markers.empty(), UsageError,
                    "give the indentation data (--measured-markers [--measured-force]) or the insertion data "
                    "(--measured-tip [--measured-insertion-markers]): one experiment per run");
    PROSTASIM_CHECK(insertion || (measured_insertion_markers.empty() && measured_insertion_force.empty()), UsageError,
                    "--measured-insertion-markers and --measured-insertion-force need --measured-tip");
    PROSTASIM_CHECK(!insertion || measured_force.empty(), UsageError,
                    "--measured-force belongs to the indentation (no guide force is measured in the insertion)");
    PROSTASIM_CHECK(options.prefix_fraction > 0.0 && options.prefix_fraction < 1.0, UsageError,
                    "--prefix-fraction must lie in (0, 1)");
    if (insertion) {
      diagnose_insertion({c, measured_tip, measured_insertion_markers, measured_insertion_force, out_dir, options, figures});
      return;
    }

    // 2. Measured data, model, markers (everything is checked before anything is written).
    print_step("diagnose", 2, "Read the measured data, the model and the scenario");
    const IndentationMeasurements measured = IndentationMeasurements::read(
        measured_markers, measured_force.empty() ? std::nullopt : std::optional<fs::path>(measured_force));
    std::optional<std::vector<MarkerDefinition>> markers =
        measured_marker_definitions(measured, c.markers, measured_markers);
    const auto twin_case = load_twin_case(c, measured.last_time_s(), markers);
    TwinCase& twin = *twin_case;
    const Observations observations = make_observations(measured, twin.noise);
    std::size_t most_parameters = 0;
    for (const auto& s : twin.forward->candidates()) most_parameters = std::max(most_parameters, s.parameters.size());
    PROSTASIM_CHECK(observations.values.size() >= 10 &&
                        static_cast<std::size_t>(observations.values.size()) > 3 * (most_parameters + 1) &&
                        measured.marker_ids().size() >= 2,
                    InputError,
                    fmt::format("{}: {} observations of {} markers are too few to fit an effect (need at least 10 "
                                "values and 2 markers)",
                                measured_markers, observations.values.size(), measured.marker_ids().size()));
    print_effective_options("diagnose", {{"case", twin.provenance},
                                         {"measured_markers", measured_markers},
                                         {"measured_force", measured_force},
                                         {"out_dir", out_dir},
                                         {"significance", options.significance},
                                         {"max_rounds", options.max_rounds},
                                         {"fits_per_round", options.fits_per_round},
                                         {"figures", figures}});
    std::cout << fmt::format("{} marker samples of {} markers, {} force samples; {} candidate effects\n",
                             measured.markers.size(), measured.marker_ids().size(), measured.force.size(),
                             twin.forward->candidates().size());

    // 3. Residual analysis of the model as it is.
    print_step("diagnose", 3, "Residual analysis: where and how the model and the measurement disagree");
    const ResidualContext context = make_residual_context(*twin.forward);
    const IndentationPrediction before = twin.forward->predict({});
    const ResidualAnalysis residual_before = analyse_residuals(measured, before, twin.noise, context);
    for (const auto& line : residual_before.findings) std::cout << "  " << line << "\n";

    // 4. Screen, fit, choose; round after round until the residual is at the noise level.
    print_step("diagnose", 4, "Name the effect: screen, fit, held-out prediction, information criteria");
    options.progress = [](const std::string& line) { std::cout << line << std::endl; };
    const ForwardModel forward = [&](const EffectValues& v) {
      return predicted_observations(twin.forward->predict(v), measured);
    };
    const DiagnosisResult result = diagnose(forward, observations, twin.forward->candidates(), options);
    std::cout << result.conclusion << "\n";

    // 5. The corrected model, rerun from its file.
    print_step("diagnose", 5, "Write the corrected model and rerun it");
    fs::create_directories(out);
    const CorrectedModelFiles files =
        write_corrected_model(c.model, twin.model, result.final_values, twin.forward->candidates(),
                              twin.forward->options().interface_pair, out);
    TwinCaseOptions rerun_options = c;
    rerun_options.model = files.model.string();
    const auto rerun_case = load_twin_case(rerun_options, measured.last_time_s(), markers);
    const IndentationPrediction after =
        rerun_case->forward->predict(prediction_effects_of(files.model, rerun_case->forward->candidates()));
    const IndentationPrediction in_memory = twin.forward->predict(result.final_values);
    const EffectSignal mismatch = effect_signal(after, in_memory, measured, twin.noise);
    const ResidualAnalysis residual_after = analyse_residuals(measured, after, twin.noise, context);
    std::cout << fmt::format("rerun of {}: differs from the fitted prediction by {:.2e} mm (markers), {:.2e} mN (force)\n",
                             files.model.string(), mismatch.marker_rms_mm, mismatch.force_rms_mN);
    for (const auto& line : residual_after.findings) std::cout << "  after: " << line << "\n";

    // 6. Report: diagnosis.json, diagnosis.txt, figures.
    print_step("diagnose", 6, "Write diagnosis.json, diagnosis.txt and figures");
    DiagnosisReportInputs report_inputs{measured, twin, result, residual_before, residual_after, before, after, files};
    nlohmann::json report = diagnosis_report_json(report_inputs);
    report["rerun_mismatch"] = to_json(mismatch);
    report["inputs"] = twin.provenance;
    report["inputs"]["measured_markers"] = measured_markers;
    report["inputs"]["measured_force"] = measured_force;
    report["elastic_runs"] = twin.forward->elastic_runs();
    report["elastic_run_seconds"] = twin.forward->elastic_seconds();
    report["wall_s"] = wall.seconds();
    if (figures) {
      const fs::path staged = out / ".diagnosis_for_plot.json";
      write_json_atomic(staged, report);
      run_python_script("plots/plot_diagnosis.py", {staged.string(), out.string()});
      fs::remove(staged);
      report["figures"] = {"diagnosis_markers.png", "diagnosis_over_time.png", "diagnosis_screening.png"};
    }
    const std::string story = diagnosis_story(report_inputs);
    write_text_atomic(out / "diagnosis.txt", story);
    write_json_atomic(out / "diagnosis.json", report);
    std::cout << story;
    std::cout << fmt::format("wrote {} in {:.1f} s ({} elastic runs), peak {:.0f} MiB\n", out.string(), wall.seconds(),
                             twin.forward->elastic_runs(), peak_memory_mib());
  });
}
