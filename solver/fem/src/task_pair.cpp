#include "prostasim/fem/task_pair.hpp"

#include <algorithm>

namespace prostasim::fem {

TaskPair::TaskPair(int threads) {
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  if (threads >= 2 && cores >= 2) worker_ = std::thread([this] { work(); });
}

TaskPair::~TaskPair() {
  if (!worker_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_one();
  worker_.join();
}

void TaskPair::work() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    wake_.wait(lock, [this] { return stop_ || state_.load() == posted; });
    if (stop_) return;
    int expected = posted;
    if (!state_.compare_exchange_strong(expected, running)) continue;  // the caller took it back
    const std::function<void()>* task = task_;
    lock.unlock();
    std::exception_ptr error;
    try {
      (*task)();
    } catch (...) {
      error = std::current_exception();
    }
    lock.lock();
    error_ = error;
    ++handed_over_;
    state_.store(idle);
    done_.notify_one();
  }
}

void TaskPair::run(const std::function<void()>& first, const std::function<void()>& second) {
  if (!worker_.joinable()) {
    first();
    second();
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    task_ = &second;
    error_ = nullptr;
    state_.store(posted);
  }
  wake_.notify_one();
  std::exception_ptr mine, theirs;
  try {
    first();
  } catch (...) {
    mine = std::current_exception();
  }
  int expected = posted;
  if (state_.compare_exchange_strong(expected, running)) {
    // Not begun: run it here rather than wait for the other thread to get a core.
    try {
      second();
    } catch (...) {
      theirs = std::current_exception();
    }
    std::lock_guard<std::mutex> lock(mutex_);
    ++taken_back_;
    state_.store(idle);
  } else {
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [this] { return state_.load() == idle; });
    theirs = error_;
  }
  if (mine) std::rethrow_exception(mine);
  if (theirs) std::rethrow_exception(theirs);
}

}  // namespace prostasim::fem
