#include "prostasim/pipeline/heartbeat.hpp"

#include <chrono>
#include <cstdio>
#include <condition_variable>
#include <mutex>
#include <thread>

namespace prostasim::pipeline {

using Clock = std::chrono::steady_clock;

void print_progress_line(const std::string& line) {
  std::fwrite(line.data(), 1, line.size(), stdout);
  std::fputc('\n', stdout);
  std::fflush(stdout);
}

struct Heartbeat::State {
  ProgressFunction progress;
  std::function<std::string(double)> still;
  std::chrono::duration<double> every;
  Clock::time_point start = Clock::now(), last_line = start;
  std::mutex mutex;  // held while a line is sent: the two threads never call `progress` at once
  std::condition_variable wake;
  bool done = false;
  std::thread watcher;

  void send(const std::string& line) {
    std::lock_guard<std::mutex> lock(mutex);
    progress(line);
    last_line = Clock::now();
  }
  void watch() {
    std::unique_lock<std::mutex> lock(mutex);
    while (!done) {
      const Clock::time_point due = last_line + std::chrono::duration_cast<Clock::duration>(every);
      if (wake.wait_until(lock, due, [this] { return done; })) break;
      if (Clock::now() < last_line + std::chrono::duration_cast<Clock::duration>(every)) continue;
      progress(still(std::chrono::duration<double>(Clock::now() - start).count()));
      last_line = Clock::now();
    }
  }
};

Heartbeat::Heartbeat(ProgressFunction progress, std::function<std::string(double)> still, double every_s) {
  if (!progress) return;
  state_ = std::make_unique<State>();
  state_->progress = std::move(progress);
  state_->still = std::move(still);
  state_->every = std::chrono::duration<double>(every_s);
  State* s = state_.get();
  wrapped_ = [s](const std::string& line) { s->send(line); };
  s->watcher = std::thread([s] { s->watch(); });
}

Heartbeat::~Heartbeat() {
  if (!state_) return;
  {
    std::lock_guard<std::mutex> lock(state_->mutex);
    state_->done = true;
  }
  state_->wake.notify_all();
  state_->watcher.join();
}

}  // namespace prostasim::pipeline
