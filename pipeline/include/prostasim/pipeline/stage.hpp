#pragma once
// The contract every stage executable follows (MFEM-example style mains):
//   int main(int argc, char** argv) {
//     return prostasim::run_stage("segment", [&] { ...numbered steps...; });
//   }
// run_stage maps exceptions to distinct exit codes and prints one clear line to stderr.
#include <chrono>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/timing.hpp"

namespace prostasim::pipeline {

// Runs a stage body; returns the process exit code. CLI11 parse errors count as usage errors.
int run_stage(const std::string& stage_name, const std::function<void()>& body);

// Prints "prostasim-<stage> effective options:" and one "  key = value" line per option.
void print_effective_options(const std::string& stage_name, const nlohmann::json& options);

// A numbered step header: "[segment] 2. Keep the largest component per organ".
void print_step(const std::string& stage_name, int number, const std::string& title);

// Progress for work longer than a few seconds: prints to stderr at most about once a second,
// "[mesh] refining: 40% (14000/35000), 3.1 s". Quiet when PROSTASIM_QUIET is set.
class Progress {
 public:
  Progress(std::string stage_name, std::string task, long long total);
  void update(long long done);
  void finish();

 private:
  std::string stage_name_;
  std::string task_;
  long long total_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_print_;
  bool finished_ = false;
};

// The bundled data folder (data/ of the source tree, or $PROSTASIM_DATA_DIR when set).
std::string data_dir();

// Helper scripts (plots) of the source tree, or $PROSTASIM_SCRIPTS_DIR when set.
std::string scripts_dir();

// Runs a Python helper script with Debian's interpreter (/usr/bin/python3, which has numpy,
// matplotlib, nibabel and meshio; $PROSTASIM_PYTHON overrides). Throws InternalError naming the
// script when it fails.
void run_python_script(const std::string& script_name, const std::vector<std::string>& arguments);

}  // namespace prostasim::pipeline
