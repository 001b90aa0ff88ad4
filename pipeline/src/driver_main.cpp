// prostasim: the pipeline driver. Runs the stages of a case folder as processes, in dependency
// order, and reruns only what is out of date (content hashes of inputs, parameters, executable
// and outputs, recorded in CASE/prostasim.lock.json). See docs/driver.md.
#include <unistd.h>

#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>

#include "case_init.hpp"
#include "export_graph.hpp"
#include "pipeline_spec.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "report_html.hpp"
#include "run_mutex.hpp"
#include "runner.hpp"

namespace fs = std::filesystem;
using namespace prostasim::driver;

namespace {
// Stage executables live beside prostasim itself (build/bin/prostasim-<stage>).
fs::path own_bin_dir(const char* argv0) {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) return self.parent_path();
  return fs::absolute(argv0).parent_path();
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"prostasim: build a patient-specific prostate model from a segmentation, "
               "rerunning only the stages that are out of date"};
  app.require_subcommand(1);
  std::string case_dir = ".";
  std::string bin_dir;
  auto add_case = [&](CLI::App* sub) {
    sub->add_option("-C,--case", case_dir, "case folder (default: the current folder)");
    sub->add_option("--bin-dir", bin_dir,
                    "folder of the stage executables (default: beside prostasim)");
  };

  InitOptions init;
  auto* init_cmd = app.add_subcommand("init", "make a case folder");
  init_cmd->add_option("case", init.case_dir, "case folder to make")->required();
  init_cmd->add_flag("--phantom", init.phantom, "build from the bundled synthetic phantom");
  init_cmd->add_option("--labels", init.labels, "a label map (NIfTI) of the user's segmentation");
  init_cmd->add_option("--label-table", init.label_table,
                       "its label table (CSV label,organ; see data/label_tables/), as the segment "
                       "stage's --label-table");
  // Every stage's --organs is the organ table; init's old name for the label table stays
  // accepted, with a warning, so existing scripts keep working.
  std::string deprecated_organs;
  init_cmd->add_option("--organs", deprecated_organs, "deprecated: use --label-table");
  init_cmd->add_option("--markers", init.markers, "marker positions (CSV), optional");
  init_cmd->add_option("--targets", init.targets,
                       "needle targets (CSV target,x_mm,y_mm,z_mm RAS, or .mrk.json): turns the plan stage on");
  init_cmd->add_option("--seed", init.seed, "phantom seed");
  init_cmd->add_flag("--force", init.force, "overwrite an existing pipeline.toml");

  RunOptions run;
  auto* run_cmd = app.add_subcommand("run", "build the named stages (all when none) and what they need");
  add_case(run_cmd);
  run_cmd->add_option("stages", run.targets, "stages to build");
  run_cmd->add_option("-j,--jobs", run.jobs, "stages to run at once")->check(CLI::Range(1, 64));
  run_cmd->add_flag("-f,--force", run.force, "rerun the named stages even when up to date");
  run_cmd->add_flag("-n,--dry-run", run.dry_run, "print what would run and why; run nothing");

  bool status_json = false;
  auto* status_cmd = app.add_subcommand("status", "list every stage as up to date or stale, with reasons");
  add_case(status_cmd);
  status_cmd->add_flag("--json", status_json, "machine-readable output");

  std::string record_stage, record_log;
  int record_exit_code = 0;
  auto* record_cmd = app.add_subcommand(
      "record", "record a stage run by another engine (the Snakemake export) in the lock file");
  add_case(record_cmd);
  record_cmd->add_option("stage", record_stage, "the stage that ran")->required();
  record_cmd->add_option("--exit-code", record_exit_code, "its exit code");
  record_cmd->add_option("--log", record_log, "its log (relative to the case)");

  std::vector<std::string> clean_targets;
  auto* clean_cmd = app.add_subcommand("clean", "remove the outputs of stages (logs are kept)");
  add_case(clean_cmd);
  clean_cmd->add_option("stages", clean_targets, "stages to clean (all when none)");

  std::string report_output;
  auto* report_cmd = app.add_subcommand("report", "write CASE/report.html, one self-contained page");
  add_case(report_cmd);
  report_cmd->add_option("-o,--output", report_output, "where to write it");

  std::string export_format = "make";
  std::string export_output;
  auto* export_cmd = app.add_subcommand("export", "write the stage graph for make or snakemake");
  add_case(export_cmd);
  export_cmd->add_option("--format", export_format, "make or snakemake")
      ->check(CLI::IsMember({"make", "snakemake"}));
  export_cmd->add_option("-o,--output", export_output,
                         "file to write (default CASE/prostasim.mk or CASE/Snakefile; - for stdout)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitUsage;
  }

  try {
    if (init_cmd->parsed()) {
      if (!deprecated_organs.empty()) {
        if (!init.label_table.empty())
          throw PipelineError("init: give the label table once, with --label-table (--organs is its old name)");
        std::cerr << "prostasim: warning: init --organs is deprecated (every stage's --organs is the "
                     "organ table); use --label-table " << deprecated_organs << "\n";
        init.label_table = deprecated_organs;
      }
      init_case(init);
      return kExitOk;
    }
    const PipelineSpec spec = load_pipeline(case_dir, own_bin_dir(argv[0]), bin_dir);
    if (run_cmd->parsed()) return run_pipeline(spec, run);
    if (status_cmd->parsed()) return print_status(spec, status_json);
    if (clean_cmd->parsed()) return clean_stages(spec, clean_targets);
    if (record_cmd->parsed()) return record_external_run(spec, record_stage, record_exit_code, record_log);
    if (report_cmd->parsed()) {
      std::cout << "prostasim: wrote " << write_report(spec, report_output).string() << "\n";
      return kExitOk;
    }
    if (export_cmd->parsed()) {
      const std::string text =
          export_format == "make" ? export_makefile(spec) : export_snakefile(spec);
      if (export_format == "make") write_command_stamps(spec);
      if (export_output == "-") {
        std::cout << text;
        return kExitOk;
      }
      const fs::path target = export_output.empty()
                                  ? spec.case_dir / (export_format == "make" ? "prostasim.mk" : "Snakefile")
                                  : fs::path(export_output);
      prostasim::pipeline::write_text_atomic(target, text);
      std::cout << "prostasim: wrote " << target.string() << "\n";
      return kExitOk;
    }
  } catch (const CaseBusyError& e) {
    std::cerr << "prostasim: " << e.what() << "\n";
    return kExitCaseBusy;
  } catch (const PipelineError& e) {
    std::cerr << "prostasim: " << e.what() << "\n";
    return kExitBadPipeline;
  } catch (const prostasim::pipeline::InputError& e) {
    std::cerr << "prostasim: " << e.what() << "\n";
    return kExitBadPipeline;
  } catch (const std::exception& e) {
    std::cerr << "prostasim: internal failure: " << e.what() << "\n";
    return 1;
  }
  return kExitUsage;
}
