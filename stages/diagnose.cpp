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

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/diagnosis/experiment_diagnosis.hpp"
#include "prostasim/pipeline/stage.hpp"

#include "experiment_case_options.hpp"
#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;
using namespace prostasim::diagnosis;

int main(int argc, char** argv) {
  return pipeline::run_stage("diagnose", [&] {
    // 1. Options.
    CLI::App app{"Name the effect that explains a simulation-measurement gap, correct the model, prove it"};
    ExperimentCaseOptions c;
    std::string measured_markers, measured_force, out_dir;
    DiagnosisOptions options;
    bool figures = true;
    ModelFloorOptions floor;
    stages::add_experiment_case_options(app, c);
    stages::add_model_floor_options(app, floor);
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
    app.add_flag("--screen-past-noise", options.screen_past_noise,
                 "when the residual test finds the noise, still screen and go on if a candidate's score is significant");
    std::string held_out_rows = "all";
    app.add_option("--held-out-rows", held_out_rows,
                   "rows the held-out prediction predicts: all (the modal floor's mode priors as one group) or "
                   "measurements (the priors always fitted)");
    app.add_flag("!--no-backward-step", options.backward_step,
                 "keep every added effect (no refit without each earlier one, no removal of what the data do not need)");
    bool detection_limits = true;
    app.add_flag("!--no-detection-limits", detection_limits,
                 "skip the candidates' detection limits (each costs up to two forward runs per parameter)");
    options.threads = 0;
    app.add_option("--threads", options.threads,
                   "indentation: forward runs at the same time (0: one per core); the result does not depend on it");
    app.add_flag("!--no-figures", figures, "skip the matplotlib figures");
    stages::parse_stage_options(app, argc, argv);
    if (!detection_limits) options.detection_powers.clear();
    PROSTASIM_CHECK(held_out_rows == "all" || held_out_rows == "measurements", pipeline::UsageError,
                    fmt::format("--held-out-rows \"{}\": give all or measurements", held_out_rows));
    options.held_out_rows = held_out_rows == "all" ? HeldOutRows::all : HeldOutRows::measurements;
    PROSTASIM_CHECK(options.significance > 0 && options.significance < 0.5, pipeline::UsageError,
                    "--significance must lie in (0, 0.5)");
    PROSTASIM_CHECK(options.max_rounds >= 1 && options.fits_per_round >= 1, pipeline::UsageError,
                    "--max-rounds and --fits-per-round must be at least 1");
    PROSTASIM_CHECK(options.threads >= 0, pipeline::UsageError, "--threads must be 0 (one per core) or positive");
    const fs::path out(out_dir);
    PROSTASIM_CHECK(fs::weakly_canonical(out / "model_corrected.json") != fs::weakly_canonical(c.model), pipeline::UsageError,
                    "--out-dir would overwrite the input model");
    const bool insertion = !measured_tip.empty();
    PROSTASIM_CHECK(insertion != !measured_markers.empty(), pipeline::UsageError,
                    "give the indentation data (--measured-markers [--measured-force]) or the insertion data "
                    "(--measured-tip [--measured-insertion-markers]): one experiment per run");
    PROSTASIM_CHECK(insertion || (measured_insertion_markers.empty() && measured_insertion_force.empty()), pipeline::UsageError,
                    "--measured-insertion-markers and --measured-insertion-force need --measured-tip");
    PROSTASIM_CHECK(!insertion || measured_force.empty(), pipeline::UsageError,
                    "--measured-force belongs to the indentation (no guide force is measured in the insertion)");
    validate(floor);
    PROSTASIM_CHECK(options.prefix_fraction > 0.0 && options.prefix_fraction < 1.0, pipeline::UsageError,
                    "--prefix-fraction must lie in (0, 1)");
    if (insertion) {
      diagnose_insertion_experiment(
          {c, measured_tip, measured_insertion_markers, measured_insertion_force, out_dir, options, figures, floor});
      return;
    }

    // 2.-6. Read, analyse, diagnose, correct and rerun, report.
    diagnose_indentation_experiment({c, measured_markers, measured_force, out_dir, options, figures, floor});
  });
}

