#pragma once
// Wall-clock and memory figures for reports and benchmarks; kept apart from the stage contract
// so that libraries can time their own work without depending on how stages run.
#include <chrono>

namespace prostasim::pipeline {

// Wall-clock stopwatch in seconds.
class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  void reset() { start_ = std::chrono::steady_clock::now(); }

 private:
  std::chrono::steady_clock::time_point start_;
};

// CPU seconds this process has used, all threads (benchmarks report it beside the wall time:
// on a loaded machine the wall time overstates the cost).
double process_cpu_seconds();

// Peak resident memory of this process in MiB (from getrusage).
double peak_memory_mib();

}  // namespace prostasim::pipeline
