#pragma once
// Two tasks at once: the caller's thread runs one, a second thread kept for the object's life
// runs the other. Why a kept thread: the split back-solve hands over work twice per time step,
// and starting a thread each time would cost about as much as the work handed over. The tasks
// must not depend on which thread runs them or when: results are then the same bytes whatever
// the timing, and with one thread (`threads` 1, or a one-core machine) the caller runs both in
// turn with the same arithmetic.
#include <condition_variable>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>

namespace prostasim::fem {

class TaskPair {
 public:
  explicit TaskPair(int threads = 2);
  ~TaskPair();
  TaskPair(const TaskPair&) = delete;
  TaskPair& operator=(const TaskPair&) = delete;

  // Runs `first` here and `second` on the kept thread (or both here, in turn); returns when
  // both are done, rethrowing the first exception either threw.
  void run(const std::function<void()>& first, const std::function<void()>& second);
  bool parallel() const { return worker_.joinable(); }

 private:
  void work();

  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void()>* task_ = nullptr;
  std::exception_ptr error_;
  bool busy_ = false, stop_ = false;
  std::thread worker_;
};

}  // namespace prostasim::fem
