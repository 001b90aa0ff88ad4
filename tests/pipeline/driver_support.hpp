#pragma once
// Helpers for the driver tests: a scratch case folder wired to fake stages, and ways to run the
// real `prostasim` executable on it (in the foreground, or in the background to kill it).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>
#include "test_paths.hpp"

namespace driver_test {
namespace fs = std::filesystem;

inline fs::path prostasim_exe() { return prostasim::testing::bin_dir() / "prostasim"; }
inline fs::path fake_stage_script() {
  return prostasim::testing::source_dir() / "tests" / "pipeline" / "fake_stages" / "fake_stage.sh";
}

inline std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

inline void write_file(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

inline std::string quote(const std::string& text) {
  std::string out = "'";
  for (char c : text) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

struct CommandResult {
  int code = -1;
  std::string output;  // stdout and stderr together
};

// Runs a shell command line, returning its exit code and output.
inline CommandResult run_shell(const std::string& command) {
  CommandResult result;
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return result;
  char buffer[4096];
  size_t n;
  while ((n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0) result.output.append(buffer, n);
  const int status = ::pclose(pipe);
  result.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return result;
}

// A fresh case folder under the system temp folder, removed by the destructor.
class ScratchCase {
 public:
  explicit ScratchCase(const std::string& name) {
    root_ = fs::temp_directory_path() /
            ("prostasim-driver-test-" + name + "-" + std::to_string(::getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_ / "bin");
  }
  ~ScratchCase() {
    std::error_code ec;
    if (!std::getenv("PROSTASIM_KEEP_TEST_CASES")) fs::remove_all(root_, ec);
  }
  const fs::path& dir() const { return root_; }
  fs::path operator/(const std::string& relative) const { return root_ / relative; }

  // bin/<name>: its own copy of the fake stage, so changing one stage's executable is possible.
  void add_executable(const std::string& name) const {
    fs::copy_file(fake_stage_script(), root_ / "bin" / name, fs::copy_options::overwrite_existing);
    fs::permissions(root_ / "bin" / name, fs::perms::owner_all, fs::perm_options::add);
  }
  void write_pipeline(const std::string& toml) const { write_file(root_ / "pipeline.toml", toml); }

  // `prostasim ARGS -C CASE` with extra environment assignments ("FAKE_FAIL=b").
  CommandResult prostasim(const std::string& args, const std::string& env = "") const {
    return run_shell(env + (env.empty() ? "" : " ") + quote(prostasim_exe().string()) + " " + args +
                     " -C " + quote(root_.string()));
  }

  // Stages the fake executables ran since the last call, in order (and forgets them).
  std::vector<std::string> take_runs() const {
    std::vector<std::string> runs;
    std::istringstream in(read_file(root_ / "runs.log"));
    for (std::string line; std::getline(in, line);)
      if (!line.empty()) runs.push_back(line);
    std::error_code ec;
    fs::remove(root_ / "runs.log", ec);
    return runs;
  }

 private:
  fs::path root_;
};

// The driver in the background, its output in a file; for killing it or racing a second one.
class BackgroundDriver {
 public:
  BackgroundDriver(const ScratchCase& scratch, const std::vector<std::string>& args,
                   const std::map<std::string, std::string>& env)
      : output_(scratch / "background-driver.out") {
    pid_ = ::fork();
    if (pid_ == 0) {
      for (const auto& [key, value] : env) ::setenv(key.c_str(), value.c_str(), 1);
      std::FILE* out = std::freopen(output_.c_str(), "w", stdout);
      if (out) ::dup2(::fileno(stdout), 2);
      std::vector<std::string> argv{prostasim_exe().string()};
      argv.insert(argv.end(), args.begin(), args.end());
      argv.push_back("-C");
      argv.push_back(scratch.dir().string());
      std::vector<char*> c_argv;
      for (auto& a : argv) c_argv.push_back(a.data());
      c_argv.push_back(nullptr);
      ::execv(c_argv[0], c_argv.data());
      ::_exit(127);
    }
  }
  ~BackgroundDriver() {
    if (pid_ > 0 && !waited_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  void signal(int number) const { ::kill(pid_, number); }
  // Exit code as a shell reports it (128 + signal when killed).
  int wait() {
    int status = 0;
    ::waitpid(pid_, &status, 0);
    waited_ = true;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
  std::string output() const { return read_file(output_); }

 private:
  pid_t pid_ = -1;
  bool waited_ = false;
  fs::path output_;
};

// Waits up to `seconds` for a file to appear.
inline bool wait_for_file(const fs::path& path, double seconds) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < deadline) {
    if (fs::exists(path) && fs::file_size(path) > 0) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

inline bool process_alive(pid_t pid) { return ::kill(pid, 0) == 0; }

}  // namespace driver_test
