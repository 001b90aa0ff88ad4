#include "export_graph.hpp"

#include <algorithm>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "command_line.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "stage_graph.hpp"
#include "staleness.hpp"

namespace prostasim::driver {

namespace {

// Executables and bundled data become variables, so a cluster checkout can point elsewhere.
std::string portable(const std::string& text, const PipelineSpec& spec, const std::string& bin_var,
                     const std::string& data_var) {
  std::string out = text;
  auto replace_all = [&](const std::string& from, const std::string& to) {
    if (from.empty()) return;
    for (size_t at = out.find(from); at != std::string::npos; at = out.find(from, at + to.size()))
      out.replace(at, from.size(), to);
  };
  replace_all(spec.bin_dir.string() + "/", bin_var + "/");
  replace_all(pipeline::data_dir(), data_var);
  return out;
}

void refuse_spaces(const PipelineSpec& spec) {
  for (const auto& stage : spec.stages)
    for (const auto* files : {&stage.inputs, &stage.outputs})
      for (const auto& [name, path] : *files)
        if (path.find_first_of(" \t:#$") != std::string::npos)
          throw PipelineError(fmt::format(
              "stage {}: path \"{}\" has a character make cannot take in a target", stage.name, path));
}

std::string identifier(const std::string& name) {
  std::string out = name;
  std::replace(out.begin(), out.end(), '-', '_');
  if (!out.empty() && std::isdigit(static_cast<unsigned char>(out[0]))) out = "_" + out;
  return out;
}

std::string python_string(const std::string& text) { return nlohmann::json(text).dump(); }

bool producer_of_path_is_inside(const std::filesystem::path& inner, const std::filesystem::path& outer) {
  const std::string a = inner.string(), b = outer.string() + "/";
  return a.compare(0, b.size(), b) == 0;
}

std::string command_stamp(const std::string& stage) { return ".prostasim/commands/" + stage + ".cmd"; }

}  // namespace

void write_command_stamps(const PipelineSpec& spec) {
  for (const auto& stage : spec.stages) {
    const std::filesystem::path path = spec.resolve(command_stamp(stage.name));
    const std::string text = shell_join(recorded_command(expand_command(stage))) + "\n";
    if (std::filesystem::exists(path) && pipeline::read_text_file(path) == text) continue;  // keep its mtime
    pipeline::write_text_atomic(path, text);
  }
}

std::string export_makefile(const PipelineSpec& spec) {
  refuse_spaces(spec);
  const auto order = plan_order(spec, {});
  std::string out;
  out += "# Stage graph of the ProstaSim case " + spec.case_dir.string() + ",\n";
  out += "# written by `prostasim export --format make`. Run it inside the case folder:\n";
  out += "#   make -f prostasim.mk -j 2            (make -n: what would run)\n";
  out += "# GNU make decides by timestamps (`prostasim run` by content hashes). Re-export after\n";
  out += "# editing pipeline.toml: the export rewrites .prostasim/commands/STAGE.cmd of each stage\n";
  out += "# whose command line changed, and make then reruns it and what follows.\n";
  out += "# Needs GNU make >= 4.3 (grouped targets '&:').\n\n";
  out += "PROSTASIM_BIN ?= " + spec.bin_dir.string() + "\n";
  out += "PROSTASIM_DATA ?= " + pipeline::data_dir() + "\n";
  out += "SHELL := /bin/bash\n\n";
  std::vector<std::string> all;
  for (const auto& name : order)
    for (const auto& [k, path] : spec.find(name)->outputs) all.push_back(path);
  out += fmt::format(".PHONY: all {}\nall: {}\n\n", fmt::join(order, " "), fmt::join(all, " "));
  for (const auto& name : order) {
    const StageSpec& stage = *spec.find(name);
    std::vector<std::string> outputs, inputs;
    for (const auto& [k, path] : stage.outputs) outputs.push_back(path);
    for (const auto& [k, path] : stage.inputs)
      inputs.push_back(portable(path, spec, "$(PROSTASIM_BIN)", "$(PROSTASIM_DATA)"));
    std::string command = shell_join(expand_command(stage));
    command = portable(command, spec, "$(PROSTASIM_BIN)", "$(PROSTASIM_DATA)");
    // '$' in an argument would be read by make: double it.
    std::string escaped;
    for (size_t i = 0; i < command.size(); ++i) {
      if (command[i] == '$' && command.compare(i, 15, "$(PROSTASIM_BIN") != 0 &&
          command.compare(i, 16, "$(PROSTASIM_DATA") != 0)
        escaped += "$$";
      else
        escaped += command[i];
    }
    const std::string log = "logs/" + name + ".make.log";
    out += fmt::format("# stage {}{}\n", name, stage.description.empty() ? "" : ": " + stage.description);
    out += fmt::format("{}: {}\n", name, fmt::join(outputs, " "));
    // The command stamp changes (on re-export) only when the command line does, so make reruns
    // a stage whose parameters changed although it only compares timestamps.
    inputs.push_back(command_stamp(name));
    out += fmt::format("{} &: {}\n", fmt::join(outputs, " "), fmt::join(inputs, " "));
    out += "\t@mkdir -p logs\n";
    out += fmt::format("\t@echo '[{}] running; log: {}'\n", name, log);
    out += fmt::format("\t{} > {} 2>&1 || {{ echo 'stage {} failed; see {}'; exit 1; }}\n\n", escaped,
                       log, name, log);
  }
  return out;
}

std::string export_snakefile(const PipelineSpec& spec) {
  const auto order = plan_order(spec, {});
  std::string out;
  out += "# Stage graph of the ProstaSim case " + spec.case_dir.string() + ",\n";
  out += "# written by `prostasim export --format snakemake`. Run it with the case as working\n";
  out += "# directory:  snakemake -s Snakefile -d CASE -j 2   (add -n for a dry run;\n";
  out += "# --config prostasim_bin=/path/to/bin to use another build, e.g. on a cluster).\n\n";
  std::error_code ec;
  const std::filesystem::path driver = std::filesystem::read_symlink("/proc/self/exe", ec);
  out += "import os, shlex\n\n";
  out += "PROSTASIM_BIN = config.get(\"prostasim_bin\", " + python_string(spec.bin_dir.string()) + ")\n";
  out += "PROSTASIM_DATA = config.get(\"prostasim_data\", " + python_string(pipeline::data_dir()) + ")\n";
  out += "# `prostasim record` writes each job's run into prostasim.lock.json, as `prostasim run`\n";
  out += "# would, so `prostasim status` agrees afterwards.\n";
  out += "PROSTASIM_DRIVER = config.get(\"prostasim_driver\", " +
         python_string(ec ? (spec.bin_dir / "prostasim").string() : driver.string()) + ")\n";
  out += "# Snakemake sets these to the rule's threads (1) in every job, while `prostasim run` leaves\n";
  out += "# the caller's environment alone: put back what the caller had (or its absence), so BLAS\n";
  out += "# runs with the same threads, and gives the same round-off, under both.\n";
  out += "THREAD_ENV = \"\".join(\"export {}={}; \".format(v, shlex.quote(os.environ[v])) if v in os.environ\n";
  out += "                     else \"unset {}; \".format(v) for v in [\"OMP_NUM_THREADS\", \"GOTO_NUM_THREADS\",\n";
  out += "                     \"OPENBLAS_NUM_THREADS\", \"MKL_NUM_THREADS\", \"VECLIB_MAXIMUM_THREADS\",\n";
  out += "                     \"NUMEXPR_NUM_THREADS\"])\n\n";
  std::vector<std::string> all;
  for (const auto& name : order)
    for (const auto& [k, path] : spec.find(name)->outputs) all.push_back(python_string(path));
  out += fmt::format("rule all:\n    input: [{}]\n\n", fmt::join(all, ", "));
  // Folders declared as outputs are directory() outputs in Snakemake.
  auto is_folder_output = [&](const std::string& path) {
    return (!path.empty() && path.back() == '/') || std::filesystem::is_directory(spec.resolve(path)) ||
           std::filesystem::path(path).extension().empty();
  };
  for (const auto& name : order) {
    const StageSpec& stage = *spec.find(name);
    out += fmt::format("rule {}:\n", identifier(name));
    if (!stage.inputs.empty()) {
      out += "    input:\n";
      for (const auto& [k, declared] : stage.inputs) {
        // Snakemake refuses an input inside another rule's directory() output: name the folder.
        std::string path = declared;
        const std::string producer = producer_of(spec, declared);
        if (!producer.empty())
          for (const auto& [o, out_path] : spec.find(producer)->outputs)
            if (spec.resolve(out_path) != spec.resolve(declared) &&
                producer_of_path_is_inside(spec.resolve(declared), spec.resolve(out_path)))
              path = out_path;
        std::string value = python_string(path);
        const std::string data = pipeline::data_dir();
        if (path.rfind(data, 0) == 0) value = "PROSTASIM_DATA + " + python_string(path.substr(data.size()));
        out += fmt::format("        {}={},\n", identifier(k), value);
      }
    }
    out += "    output:\n";
    for (const auto& [k, path] : stage.outputs)
      out += fmt::format("        {}={},\n", identifier(k),
                         is_folder_output(path) ? "directory(" + python_string(path) + ")"
                                                : python_string(path));
    out += fmt::format("    log: {}\n", python_string("logs/" + name + ".snakemake.log"));
    std::string command = portable(shell_join(expand_command(stage)), spec, "{PROSTASIM_BIN}",
                                   "{PROSTASIM_DATA}");
    // Snakemake's "params" rerun trigger sees a changed command line (parameters included);
    // changes to the shell text alone would go unnoticed.
    // Only a fingerprint: braces become parentheses, since Snakemake reads braces in params as
    // wildcards even when doubled.
    std::string recorded = shell_join(recorded_command(expand_command(stage)));
    std::replace(recorded.begin(), recorded.end(), '{', '(');
    std::replace(recorded.begin(), recorded.end(), '}', ')');
    out += fmt::format("    params: command={}\n", python_string(recorded));
    // Snakemake formats the shell string: braces that are not our variables are doubled.
    std::string escaped;
    for (size_t i = 0; i < command.size(); ++i) {
      if (command.compare(i, 15, "{PROSTASIM_BIN}") == 0) {
        escaped += "{PROSTASIM_BIN}";
        i += 14;
      } else if (command.compare(i, 16, "{PROSTASIM_DATA}") == 0) {
        escaped += "{PROSTASIM_DATA}";
        i += 15;
      } else if (command[i] == '{' || command[i] == '}') {
        escaped += std::string(2, command[i]);
      } else {
        escaped += command[i];
      }
    }
    // Under Snakemake's `set -euo pipefail`: keep the exit code, record it, then exit with it.
    out += fmt::format(
        "    shell: THREAD_ENV + {}\n\n",
        python_string(escaped + " > {log} 2>&1 && code=0 || code=$?; {PROSTASIM_DRIVER} record " + name +
                      " -C . --bin-dir {PROSTASIM_BIN} --log {log} --exit-code $code >> {log} 2>&1; "
                      "exit $code"));
  }
  return out;
}

}  // namespace prostasim::driver
