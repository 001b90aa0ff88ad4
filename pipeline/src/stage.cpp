#include "prostasim/pipeline/stage.hpp"

#include <sys/resource.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <iostream>

#include <fmt/format.h>

namespace prostasim::pipeline {

int run_stage(const std::string& stage_name, const std::function<void()>& body) {
  const std::string prefix = "prostasim-" + stage_name;
  try {
    body();
    return static_cast<int>(ExitCode::success);
  } catch (const UsageError& e) {
    std::cerr << prefix << ": usage error: " << e.what() << "\n";
    return static_cast<int>(ExitCode::usage);
  } catch (const InputError& e) {
    std::cerr << prefix << ": bad input: " << e.what() << "\n";
    return static_cast<int>(ExitCode::bad_input);
  } catch (const std::exception& e) {
    std::cerr << prefix << ": internal failure: " << e.what() << "\n";
    return static_cast<int>(ExitCode::internal_failure);
  }
}

void print_effective_options(const std::string& stage_name, const nlohmann::json& options) {
  std::cout << "prostasim-" << stage_name << " effective options:\n";
  for (auto it = options.begin(); it != options.end(); ++it) {
    std::cout << "  " << it.key() << " = "
              << (it->is_string() ? it->get<std::string>() : it->dump()) << "\n";
  }
  std::cout.flush();
}

void print_step(const std::string& stage_name, int number, const std::string& title) {
  std::cout << "[" << stage_name << "] " << number << ". " << title << std::endl;
}

Progress::Progress(std::string stage_name, std::string task, long long total)
    : stage_name_(std::move(stage_name)),
      task_(std::move(task)),
      total_(total),
      start_(std::chrono::steady_clock::now()),
      last_print_(start_) {}

void Progress::update(long long done) {
  if (std::getenv("PROSTASIM_QUIET")) return;
  const auto now = std::chrono::steady_clock::now();
  if (now - last_print_ < std::chrono::seconds(1)) return;
  last_print_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double percent = total_ > 0 ? 100.0 * static_cast<double>(done) / total_ : 0.0;
  std::cerr << fmt::format("[{}] {}: {:.0f}% ({}/{}), {:.1f} s\n", stage_name_, task_, percent,
                           done, total_, elapsed);
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  if (std::getenv("PROSTASIM_QUIET")) return;
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  std::cerr << fmt::format("[{}] {}: done ({}), {:.2f} s\n", stage_name_, task_, total_, elapsed);
}

std::string data_dir() {
  if (const char* env = std::getenv("PROSTASIM_DATA_DIR")) return env;
  return PROSTASIM_DATA_DIR;
}

std::string scripts_dir() {
  if (const char* env = std::getenv("PROSTASIM_SCRIPTS_DIR")) return env;
  return PROSTASIM_SCRIPTS_DIR;
}

namespace {
std::string shell_quote(const std::string& text) {
  std::string quoted = "'";
  for (char c : text) quoted += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}
}  // namespace

void run_python_script(const std::string& script_name, const std::vector<std::string>& arguments) {
  const char* env = std::getenv("PROSTASIM_PYTHON");
  const std::string python = env ? env : "/usr/bin/python3";
  const std::string script = scripts_dir() + "/" + script_name;
  std::string command = shell_quote(python) + " " + shell_quote(script);
  for (const auto& argument : arguments) command += " " + shell_quote(argument);
  std::cout.flush();
  const int status = std::system(command.c_str());
  PROSTASIM_CHECK(status == 0, InternalError,
                  fmt::format("{} failed (status {}): {}", script_name, status, command));
}

}  // namespace prostasim::pipeline
