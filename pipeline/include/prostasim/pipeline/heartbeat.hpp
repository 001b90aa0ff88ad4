#pragma once
// A progress line whenever a long call has been silent for a while. Libraries whose work sits in
// one long call of another library (CGAL's mesh refinement, perturbation and exudation print
// nothing for tens of seconds on a large label map) wrap their progress function in a Heartbeat:
// every line sent through `progress()` resets the silence, and a watcher thread sends
// `still(seconds since the heartbeat began)` after each `every_s` seconds without a line. So a
// stage is never silent longer than `every_s`, and a run that reports often gets no extra lines.
// The progress function is then called from two threads (never at once): it must not write to a
// stream another thread redirects (write with C stdio, as the stages do).
#include <functional>
#include <memory>
#include <string>

namespace prostasim::pipeline {

using ProgressFunction = std::function<void(const std::string&)>;

// A stage's progress line on stdout (C stdio, flushed): safe from a heartbeat's thread and while a
// library redirects std::cout (CGAL's own chatter is silenced that way).
void print_progress_line(const std::string& line);

class Heartbeat {
 public:
  // An empty `progress` makes a heartbeat that does nothing (no thread).
  Heartbeat(ProgressFunction progress, std::function<std::string(double seconds)> still, double every_s = 5.0);
  ~Heartbeat();
  Heartbeat(const Heartbeat&) = delete;
  Heartbeat& operator=(const Heartbeat&) = delete;

  // The wrapped progress function (empty when `progress` was); valid while the heartbeat lives.
  const ProgressFunction& progress() const { return wrapped_; }

 private:
  struct State;
  std::unique_ptr<State> state_;
  ProgressFunction wrapped_;
};

}  // namespace prostasim::pipeline
