#include "prostasim/diagnosis/experiment_diagnosis.hpp"

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <optional>
#include <thread>

#include <fmt/format.h>

#include "diagnosis_report.hpp"
#include "forward_worker_pool.hpp"
#include "insertion_report.hpp"
#include "prostasim/diagnosis/effect_model_file.hpp"
#include "prostasim/diagnosis/indentation_residuals.hpp"
#include "prostasim/diagnosis/insertion_measurements.hpp"
#include "prostasim/diagnosis/insertion_residuals.hpp"
#include "prostasim/diagnosis/mesh_gain.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/hashing.hpp"
#include "prostasim/pipeline/stage.hpp"

namespace fs = std::filesystem;

namespace prostasim::diagnosis {
namespace {

// The measured markers' definitions: from --markers (only those measured; unknown ids named) or
// from the positions in the measured file.
std::vector<contact::MarkerDefinition> measured_marker_definitions(const IndentationMeasurements& measured,
                                                          const std::string& markers_file,
                                                          const std::string& measured_file) {
  if (markers_file.empty()) return measured.marker_definitions();
  std::vector<contact::MarkerDefinition> defined = contact::read_marker_definitions(markers_file);
  std::vector<contact::MarkerDefinition> used;
  std::string missing;
  for (int id : measured.marker_ids()) {
    const auto it = std::find_if(defined.begin(), defined.end(), [&](const auto& d) { return d.id == id; });
    if (it == defined.end()) missing += (missing.empty() ? "" : ", ") + std::to_string(id);
    else used.push_back(*it);
  }
  PROSTASIM_CHECK(missing.empty(), pipeline::InputError,
                  fmt::format("{}: measured markers {} are not among the model's markers ({})", measured_file, missing,
                              markers_file));
  return used;
}

// What the refined meshes' null predictions depend on besides the meshes and the model file:
// the resolved experiment (scenario, pose, travel, hold, steps), the markers and the sampling.
nlohmann::json floor_key(const nlohmann::json& provenance, const std::vector<contact::MarkerDefinition>& markers,
                         const Observations& observations) {
  std::string sampling;
  for (const auto& label : observations.labels) sampling += label + "\n";
  for (const auto& m : markers)
    sampling += fmt::format("{} {:.17g} {:.17g} {:.17g}\n", m.id, m.position_mm.x(), m.position_mm.y(), m.position_mm.z());
  nlohmann::json key = provenance;
  key["scenario_sha256"] = provenance.contains("scenario_file")
                               ? pipeline::sha256_file_hex(provenance.at("scenario_file").get<std::string>())
                               : pipeline::sha256_file_hex(provenance.at("insertion_scenario_file").get<std::string>());
  key["sampling_sha256"] = pipeline::sha256_hex(sampling);
  // No file paths: the same case read from another folder (or by a build elsewhere, whose bundled
  // data lie elsewhere) must find its predictions. The model file is hashed by the floor itself,
  // the scenario and the markers by the two hashes above, the phantom enters through the resolved
  // pose, and the instruments' noise does not change a noise-free prediction.
  for (const char* path : {"model", "scenario_file", "insertion_scenario_file", "markers", "phantom", "noise"}) key.erase(path);
  return key;
}

int parameter_count(const EffectValues& values) {
  int n = 0;
  for (const auto& [name, v] : values) n += static_cast<int>(v.size());
  return n;
}

ModelFloorSettings floor_settings_of(const ModelFloorOptions& options, std::vector<std::string> ratio_channels) {
  ModelFloorSettings s;
  s.ratio_channels = std::move(ratio_channels);
  s.unknown_fraction = options.unknown_fraction;
  s.form = options.form;
  s.remainder = options.remainder;
  return s;
}

// Each candidate parameter's corrected sensitivity at the null (one forward run each, its
// finite-difference step, downward where the null is the range's upper end): the directions along
// which calibrate_floor_along sizes the modal floor.
std::vector<FloorDirection> candidate_directions(const ModelFloor& floor, IndentationForward& forward,
                                                 const IndentationMeasurements& measured,
                                                 const IndentationPrediction& at_null) {
  const Eigen::VectorXd null_rows = floor.correct(predicted_indentation_observations(at_null, measured));
  std::vector<FloorDirection> directions;
  for (const auto& spec : forward.candidates())
    for (std::size_t p = 0; p < spec.parameters.size(); ++p) {
      const EffectParameter& q = spec.parameters[p];
      const Eigen::VectorXd rows = floor.correct(
          predicted_indentation_observations(forward.predict({{spec.name, one_step_from_null(spec, p)}}), measured));
      directions.push_back({spec.parameters.size() > 1 ? spec.name + ":" + q.name : spec.name, rows - null_rows});
    }
  return directions;
}

// diagnosis.json's model_floor after the last effect: the floor, what the corrected model leaves
// against noise + floor (over every judged row: with modes, their amplitudes' rows too, so the
// chi-square is the floor's r^T C^-1 r) and, with modes, their fitted amplitudes.
nlohmann::json final_floor_record(const ModelFloor& floor, const Observations& observations, const Observations& judged,
                                  const Eigen::VectorXd& predicted, int fitted_parameters, double significance) {
  nlohmann::json record = floor.record;
  record["unexplained_residual"] = unexplained_residual(floor.with_mode_rows(observations), judged, predicted,
                                                        fitted_parameters, significance, floor.active);
  if (floor.modal()) {
    const Eigen::VectorXd a = predicted.tail(floor.modes.cols());
    nlohmann::json amplitudes = nlohmann::json::object();
    for (Eigen::Index k = 0; k < a.size(); ++k) amplitudes[floor.mode_names[static_cast<std::size_t>(k)]] = a[k];
    record["unexplained_residual"]["mode_amplitudes_prior_sd"] = amplitudes;
  }
  return record;
}

// The floor's lines of diagnosis.txt.
std::string floor_story(const nlohmann::json& floor) {
  if (floor.value("mode", "none") == "none")
    return "\nModel floor: none carried (--model-floor none): the residual is judged against the instrument noise "
           "alone.\n   " + floor.at("unexplained_residual").at("statement").get<std::string>() + "\n";
  std::string s = fmt::format("\nModel floor ({} refined mesh(es) at {}x the tetrahedra, correction {}):\n",
                              floor.at("meshes").size(), floor.at("tet_ratio").get<double>(),
                              floor.at("correction").get<std::string>());
  const bool modal = floor.value("form", "diagonal") == "modal";
  if (modal) {
    std::string names;
    for (const auto& m : floor.at("modes")) names += (names.empty() ? "" : ", ") + m.at("mode").get<std::string>();
    s += fmt::format("   carried as {} correlated modes with a unit prior each ({}) and a remainder per row\n",
                     floor.at("modes").size(), names);
  }
  for (const auto& [channel, c] : floor.at("channels").items())
    if (modal)
      s += fmt::format("   {}: refined - model {:.2f} sigma RMS, corrected by {}; what the correction does not know: "
                       "modes of {:.2f} sigma RMS (seed scatter {:.1f}% of the difference) and a remainder of {:.2f} "
                       "sigma per row (leave-one-out)\n",
                       channel, c.at("difference_rms_over_noise").get<double>(), c.at("corrected_by").get<std::string>(),
                       c.at("modes_sd_rms_over_noise").get<double>(),
                       100.0 * c.at("seed_scatter_over_difference").get<double>(),
                       c.at("remainder_sigma_over_noise").get<double>());
    else
      s += fmt::format("   {}: refined - model {:.2f} sigma RMS, corrected by {}; what the correction does not know "
                       "{:.2f} sigma RMS (seed scatter {:.1f}% of the difference)\n",
                       channel, c.at("difference_rms_over_noise").get<double>(), c.at("corrected_by").get<std::string>(),
                       c.at("floor_sigma_rms_over_noise").get<double>(),
                       100.0 * c.at("seed_scatter_over_difference").get<double>());
  for (const auto& [channel, c] : floor.at("unexplained_residual").at("channels").items())
    if (channel == "model_floor_modes")
      s += fmt::format("   after the last effect, the modes' fitted amplitudes: {:.2f} prior sd RMS\n",
                       c.at("rms_over_noise").get<double>());
    else
      s += fmt::format("   after the last effect, {}: {:.2f} sigma RMS over the noise, {:.2f} over noise + floor{}\n",
                       channel, c.at("rms_over_noise").get<double>(), c.at("rms_over_noise_and_floor").get<double>(),
                       modal ? " (the modes at their fitted amplitudes)" : "");
  return s + "   " + floor.at("unexplained_residual").at("statement").get<std::string>() + "\n" +
         mesh_gain_story(floor.value("mesh_gains", nlohmann::json::array()));
}

}  // namespace

void diagnose_insertion_experiment(InsertionDiagnosisInputs in) {
  pipeline::Stopwatch wall;
  const ExperimentCaseOptions& c = in.case_options;
  const fs::path out(in.out_dir);

  // 2. Measured data, model, scenario (everything is checked before anything is written).
  pipeline::print_step("diagnose", 2, "Read the measured tip (and markers), the model and the insertion scenario");
  const InsertionMeasurements measured = InsertionMeasurements::read(
      in.measured_tip, in.measured_markers.empty() ? std::nullopt : std::optional<fs::path>(in.measured_markers),
      in.measured_force.empty() ? std::nullopt : std::optional<fs::path>(in.measured_force));
  std::vector<contact::MarkerDefinition> markers;
  if (measured.has_markers())
    markers = measured_marker_definitions(measured.markers, c.markers, in.measured_markers);
  const auto insertion_case = load_insertion_case(c, markers);
  InsertionCase& ins = *insertion_case;
  const InsertionPrediction before = ins.forward->predict({});
  check_insertion_measurements(measured, before);
  const Observations observations = make_insertion_observations(measured, ins.noise);
  validate(in.floor);
  PROSTASIM_CHECK(in.floor.gain_meshes == 0, pipeline::UsageError,
                  "--model-floor-gain-meshes: the mesh gains are measured for the indentation only; give 0 for the insertion");
  pipeline::print_effective_options("diagnose", {{"experiment", "insertion"},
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
  pipeline::print_step("diagnose", 3, "Residual analysis: where and how the simulated and the measured tip disagree");
  const Eigen::Vector3d axis = ins.settings.needle.axis.value_or(ins.settings.guide.travel_direction).normalized();
  const InsertionResidualAnalysis residual_before =
      analyse_insertion_residuals(measured, before, ins.noise, axis, ins.settings.needle.bevel_side);
  for (const auto& line : residual_before.findings) std::cout << "  " << line << "\n";

  // 4. Screen, fit, choose; fit the first part of the insertion and predict the rest.
  pipeline::print_step("diagnose", 4, "Name the effect: screen, fit, held-out prediction, information criteria");
  DiagnosisOptions options = in.options;
  options.held_out = HeldOutScheme::fit_prefix_predict_rest;
  options.threads = 1;  // the insertion forward model reuses one factorisation: one caller at a time
  options.progress = [](const std::string& line) { std::cout << line << std::endl; };
  // The model floor: every insertion channel is corrected by an offset (the needle's axial force
  // does not depend on the mesh).
  ModelFloorOptions floor_options = in.floor;
  floor_options.correction = "offset";
  const ModelFloor floor = estimate_model_floor(
      floor_options, c.model, out, observations, predicted_insertion_observations(before, measured),
      [&](const scenario::ScenarioModel& refined) {
        return predicted_insertion_observations(insertion_case_on(ins, refined)->forward->predict({}), measured);
      },
      floor_key(ins.provenance, ins.markers, observations), floor_settings_of(floor_options, {}));
  const Observations judged = floor.judged(observations);
  options.per_channel_test = floor.active;
  const ForwardModel forward = [&](const EffectValues& v) {
    return floor.predict(predicted_insertion_observations(ins.forward->predict(v), measured));
  };
  const DiagnosisResult result = diagnose(forward, judged, ins.forward->candidates(), options);
  std::cout << result.conclusion << "\n";

  // 5. The corrected model and scenario, rerun from their files.
  pipeline::print_step("diagnose", 5, "Write the corrected model and scenario and rerun them");
  fs::create_directories(out);
  const CorrectedModelFiles files = write_corrected_model(c.model, ins.model, result.final_values,
                                                          ins.forward->candidates(), ins.forward->options().interface_pair, out);
  const fs::path scenario = write_corrected_scenario(ins.scenario_file, result.final_values, ins.forward->candidates(),
                                                     out / "scenario_corrected.json");
  ExperimentCaseOptions rerun_options = c;
  rerun_options.model = files.model.string();
  rerun_options.insertion_scenario_file = scenario.string();
  const auto rerun_case = load_insertion_case(rerun_options, markers);
  const InsertionPrediction after = rerun_case->forward->predict({});
  const InsertionPrediction in_memory = ins.forward->predict(result.final_values);
  // What the corrected model leaves after the last effect, against noise + floor.
  const nlohmann::json floor_record = final_floor_record(
      floor, observations, judged, floor.predict(predicted_insertion_observations(in_memory, measured)),
      parameter_count(result.final_values), options.significance);
  std::cout << floor_record["unexplained_residual"]["statement"].get<std::string>() << "\n";
  const InsertionSignal mismatch = insertion_signal(after, in_memory, measured, ins.noise);
  const InsertionResidualAnalysis residual_after =
      analyse_insertion_residuals(measured, after, ins.noise, axis, ins.settings.needle.bevel_side);
  std::cout << fmt::format("rerun of {} with {}: differs from the fitted prediction by {:.2e} mm (tip), {:.2e} mm "
                           "(markers)\n",
                           files.model.string(), scenario.string(), mismatch.tip_rms_mm, mismatch.marker_rms_mm);
  for (const auto& line : residual_after.findings) std::cout << "  after: " << line << "\n";

  // 6. Report.
  pipeline::print_step("diagnose", 6, "Write diagnosis.json, diagnosis.txt and figures");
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
  report["model_floor"] = floor_record;
  write_model_floor_csv(out / "model_floor.csv", observations, floor);
  report["wall_s"] = wall.seconds();
  if (in.figures) {
    const fs::path staged = out / ".diagnosis_for_plot.json";
    pipeline::write_json_atomic(staged, report);
    pipeline::run_python_script("plots/plot_insertion_diagnosis.py", {staged.string(), out.string()});
    fs::remove(staged);
    report["figures"] = {"diagnosis_tip.png"};
  }
  const std::string story = insertion_story(report_inputs) + floor_story(floor_record);
  pipeline::write_text_atomic(out / "diagnosis.txt", story);
  pipeline::write_json_atomic(out / "diagnosis.json", report);
  std::cout << story;
  std::cout << fmt::format("wrote {} in {:.1f} s ({} runs, {} condensations), peak {:.0f} MiB\n", out.string(),
                           wall.seconds(), ins.forward->runs(), ins.forward->condensations(), pipeline::peak_memory_mib());
}

void diagnose_indentation_experiment(IndentationDiagnosisInputs in) {
  pipeline::Stopwatch wall;
  const ExperimentCaseOptions& c = in.case_options;
  const std::string& measured_markers = in.measured_markers;
  const std::string& measured_force = in.measured_force;
  const std::string& out_dir = in.out_dir;
  DiagnosisOptions options = in.options;
  if (options.threads <= 0) options.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const bool figures = in.figures;
  const fs::path out(out_dir);

  // 2. Measured data, model, markers (everything is checked before anything is written).
  pipeline::print_step("diagnose", 2, "Read the measured data, the model and the scenario");
  const IndentationMeasurements measured = IndentationMeasurements::read(
      measured_markers, measured_force.empty() ? std::nullopt : std::optional<fs::path>(measured_force));
  std::optional<std::vector<contact::MarkerDefinition>> markers =
      measured_marker_definitions(measured, c.markers, measured_markers);
  const auto indentation_case = load_indentation_case(c, measured.last_time_s(), markers);
  IndentationCase& indentation = *indentation_case;
  // The workers are forked before the first simulation starts CHOLMOD's OpenMP threads; in a
  // process that already runs threads there are none, and the runs go one at a time.
  const int asked_threads = options.threads;
  options.threads = indentation.forward->use_workers(options.threads);
  if (options.threads < asked_threads)
    std::cout << fmt::format("forward runs one at a time: the process already runs {} threads, so no worker "
                             "process can be forked safely\n",
                             ForwardWorkerPool::process_threads());
  const Observations observations = make_indentation_observations(measured, indentation.noise);
  validate(in.floor);
  std::size_t most_parameters = 0;
  for (const auto& s : indentation.forward->candidates()) most_parameters = std::max(most_parameters, s.parameters.size());
  PROSTASIM_CHECK(observations.values.size() >= 10 &&
                      static_cast<std::size_t>(observations.values.size()) > 3 * (most_parameters + 1) &&
                      measured.marker_ids().size() >= 2,
                  pipeline::InputError,
                  fmt::format("{}: {} observations of {} markers are too few to fit an effect (need at least 10 "
                              "values and 2 markers)",
                              measured_markers, observations.values.size(), measured.marker_ids().size()));
  pipeline::print_effective_options("diagnose", {{"case", indentation.provenance},
                                       {"measured_markers", measured_markers},
                                       {"measured_force", measured_force},
                                       {"out_dir", out_dir},
                                       {"significance", options.significance},
                                       {"max_rounds", options.max_rounds},
                                       {"fits_per_round", options.fits_per_round},
                                       {"screen_past_noise", options.screen_past_noise},
                                       {"backward_step", options.backward_step},
                                       {"held_out_rows", options.held_out_rows == HeldOutRows::all ? "all" : "measurements"},
                                       {"detection_powers", options.detection_powers},
                                       {"threads", options.threads},
                                       {"figures", figures}});
  std::cout << fmt::format("{} marker samples of {} markers, {} force samples; {} candidate effects\n",
                           measured.markers.size(), measured.marker_ids().size(), measured.force.size(),
                           indentation.forward->candidates().size());

  // 3. Residual analysis of the model as it is.
  pipeline::print_step("diagnose", 3, "Residual analysis: where and how the model and the measurement disagree");
  const ResidualContext context = make_residual_context(*indentation.forward);
  const IndentationPrediction before = indentation.forward->predict({});
  const IndentationResidualAnalysis residual_before = analyse_indentation_residuals(measured, before, indentation.noise, context);
  for (const auto& line : residual_before.findings) std::cout << "  " << line << "\n";

  // 4. Screen, fit, choose; round after round until the residual is at the noise level.
  pipeline::print_step("diagnose", 4, "Name the effect: screen, fit, held-out prediction, information criteria");
  options.progress = [](const std::string& line) { std::cout << line << std::endl; };
  // The model floor: the guide force corrected by the refined / model ratio (a stiffening mesh
  // error scales the force and its sensitivities alike), the markers by an offset.
  const ModelFloorSettings floor_settings =
      floor_settings_of(in.floor, in.floor.correction == "ratio" ? std::vector<std::string>{"force"} : std::vector<std::string>{});
  const nlohmann::json experiment_key = floor_key(indentation.provenance, indentation.markers, observations);
  ModelFloor floor = estimate_model_floor(
      in.floor, c.model, out, observations, predicted_indentation_observations(before, measured),
      [&](const scenario::ScenarioModel& refined) {
        return predicted_indentation_observations(indentation_case_on(indentation, refined)->forward->predict({}), measured);
      },
      experiment_key, floor_settings);
  if (in.floor.along_candidates && floor.modal())
    calibrate_floor_along(floor, observations, candidate_directions(floor, *indentation.forward, measured, before),
                          in.floor.along_size);
  const Observations judged = floor.judged(observations);
  options.per_channel_test = floor.active;
  // Not options.screen_past_noise: a candidate's own score test is only as good as the floor's
  // variance in that candidate's direction, and there the floor is short in either form (on the
  // nodal phantom a fine-mesh truth's own mesh error scores 11-12 on one dof along the rectal
  // wall's sensitivity for the trials' truth mesh, up to 106 or 237 along others for another
  // seed; with it 3 of 5 nulls named a rectal wall x 1.25). docs/benchmarks/diagnosis.md.
  const ForwardModel forward = [&](const EffectValues& v) {
    return floor.predict(predicted_indentation_observations(indentation.forward->predict(v), measured));
  };
  const DiagnosisResult result = diagnose(forward, judged, indentation.forward->candidates(), options);
  std::cout << result.conclusion << "\n";
  // The fitted magnitudes on the refined meshes' scale (--model-floor-gain-meshes).
  const std::vector<MeshGain> gains = estimate_mesh_gains(
      in.floor, c.model, out, floor, observations, indentation.forward->candidates(), result.final_values,
      [&](const scenario::ScenarioModel* model, const EffectValues& v) {
        return predicted_indentation_observations(
            model ? indentation_case_on(indentation, *model)->forward->predict(v) : indentation.forward->predict(v), measured);
      },
      experiment_key);

  // 5. The corrected model, rerun from its file.
  pipeline::print_step("diagnose", 5, "Write the corrected model and rerun it");
  fs::create_directories(out);
  const CorrectedModelFiles files =
      write_corrected_model(c.model, indentation.model, result.final_values, indentation.forward->candidates(),
                            indentation.forward->options().interface_pair, out);
  // The corrected model read back from its file, in the diagnosis' experiment: the guide where
  // the diagnosis placed it. (Resolving the anatomy pose again on the corrected mesh would move
  // it: interface_sliding's layers take tetrahedra from the prostate, whose centroid the pose
  // aims at; 2 mm on the coarse phantom, 56 mN in the force.)
  const auto rerun_case = indentation_case_on(indentation, scenario::read_scenario_model(files.model.string()));
  const IndentationPrediction after =
      rerun_case->forward->predict(prediction_effects_of(files.model, rerun_case->forward->candidates()));
  const IndentationPrediction in_memory = indentation.forward->predict(result.final_values);
  nlohmann::json floor_record = final_floor_record(
      floor, observations, judged, floor.predict(predicted_indentation_observations(in_memory, measured)),
      parameter_count(result.final_values), options.significance);
  if (!gains.empty()) floor_record["mesh_gains"] = to_json(gains);
  std::cout << floor_record["unexplained_residual"]["statement"].get<std::string>() << "\n";
  const IndentationSignal mismatch = indentation_signal(after, in_memory, measured, indentation.noise);
  const IndentationResidualAnalysis residual_after = analyse_indentation_residuals(measured, after, indentation.noise, context);
  std::cout << fmt::format("rerun of {}: differs from the fitted prediction by {:.2e} mm (markers), {:.2e} mN (force)\n",
                           files.model.string(), mismatch.marker_rms_mm, mismatch.force_rms_mN);
  for (const auto& line : residual_after.findings) std::cout << "  after: " << line << "\n";

  // 6. Report: diagnosis.json, diagnosis.txt, figures.
  pipeline::print_step("diagnose", 6, "Write diagnosis.json, diagnosis.txt and figures");
  DiagnosisReportInputs report_inputs{measured, indentation, result, residual_before, residual_after, before, after, files};
  nlohmann::json report = diagnosis_report_json(report_inputs);
  report["rerun_mismatch"] = to_json(mismatch);
  report["inputs"] = indentation.provenance;
  report["inputs"]["measured_markers"] = measured_markers;
  report["inputs"]["measured_force"] = measured_force;
  report["elastic_runs"] = indentation.forward->elastic_runs();
  report["elastic_run_seconds"] = indentation.forward->elastic_seconds();
  report["model_floor"] = floor_record;
  write_model_floor_csv(out / "model_floor.csv", observations, floor);
  report["wall_s"] = wall.seconds();
  if (figures) {
    const fs::path staged = out / ".diagnosis_for_plot.json";
    pipeline::write_json_atomic(staged, report);
    pipeline::run_python_script("plots/plot_diagnosis.py", {staged.string(), out.string()});
    fs::remove(staged);
    report["figures"] = {"diagnosis_markers.png", "diagnosis_over_time.png", "diagnosis_screening.png"};
  }
  const std::string story = diagnosis_story(report_inputs) + floor_story(floor_record);
  pipeline::write_text_atomic(out / "diagnosis.txt", story);
  pipeline::write_json_atomic(out / "diagnosis.json", report);
  std::cout << story;
  std::cout << fmt::format("wrote {} in {:.1f} s ({} elastic runs), peak {:.0f} MiB\n", out.string(), wall.seconds(),
                           indentation.forward->elastic_runs(), pipeline::peak_memory_mib());
}

}  // namespace prostasim::diagnosis
