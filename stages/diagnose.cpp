// prostasim-diagnose: where simulation and measurement disagree, which physical effect explains
// it, the corrected model, and the proof that the gap shrinks.
//   prostasim-diagnose --model model/model.json --phantom phantom/phantom.json
//                      --measured-markers measured/markers.csv --measured-force measured/force.csv
//                      --out-dir diagnosis
// Writes diagnosis.json, diagnosis.txt (the story), model_corrected.json (+ mesh_corrected.msh when
// the interface effect is added), before/after figures. The input model is never modified; on bad
// input nothing is written.
#include <filesystem>
#include <iostream>
#include <sstream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/meshing/mesh_io.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "prostasim/solver/effect_model_file.hpp"
#include "prostasim/solver/twin_report.hpp"
#include "prostasim/solver/model.hpp"
#include "prostasim/solver/residual_analysis.hpp"
#include "prostasim/solver/twin_case.hpp"

#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;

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
    app.add_option("--measured-markers", measured_markers, "measured markers.csv (time_s, marker, [x_mm..], dx_mm..)")
        ->required();
    app.add_option("--measured-force", measured_force, "measured force.csv (time_s, contact_force_mN)");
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

    // 2. Measured data, model, markers (everything is checked before anything is written).
    print_step("diagnose", 2, "Read the measured data, the model and the scenario");
    const IndentationMeasurements measured = IndentationMeasurements::read(
        measured_markers, measured_force.empty() ? std::nullopt : std::optional<fs::path>(measured_force));
    std::optional<std::vector<MarkerDefinition>> markers;
    if (c.markers.empty()) {
      markers = measured.marker_definitions();
    } else {
      std::vector<MarkerDefinition> defined = read_marker_definitions(c.markers);
      std::vector<MarkerDefinition> used;
      std::string missing;
      for (int id : measured.marker_ids()) {
        const auto it = std::find_if(defined.begin(), defined.end(), [&](const auto& d) { return d.id == id; });
        if (it == defined.end()) missing += (missing.empty() ? "" : ", ") + std::to_string(id);
        else used.push_back(*it);
      }
      PROSTASIM_CHECK(missing.empty(), InputError,
                      fmt::format("{}: measured markers {} are not among the model's markers ({})", measured_markers,
                                  missing, c.markers));
      markers = used;
    }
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
