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
    wake_.wait(lock, [this] { return stop_ || task_ != nullptr; });
    if (stop_) return;
    const std::function<void()>* task = task_;
    lock.unlock();
    std::exception_ptr error;
    try {
      (*task)();
    } catch (...) {
      error = std::current_exception();
    }
    lock.lock();
    task_ = nullptr;
    error_ = error;
    busy_ = false;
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
    busy_ = true;
    error_ = nullptr;
  }
  wake_.notify_one();
  std::exception_ptr mine;
  try {
    first();
  } catch (...) {
    mine = std::current_exception();
  }
  std::exception_ptr theirs;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [this] { return !busy_; });
    theirs = error_;
  }
  if (mine) std::rethrow_exception(mine);
  if (theirs) std::rethrow_exception(theirs);
}

}  // namespace prostasim::fem
