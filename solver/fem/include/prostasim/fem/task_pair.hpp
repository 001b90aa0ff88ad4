#pragma once
// Two tasks at once: the caller's thread runs one, a second thread kept for the object's life
// runs the other. Why a kept thread: the split back-solve hands over work twice per time step,
// and starting a thread each time would cost about as much as the work handed over. When the
// second thread has not started its task by the time the caller finished its own (a busy
// machine: the thread waits for a core), the caller runs it too, so a loaded machine costs no
// more than one thread would. The tasks must not depend on which thread runs them or when:
// results are then the same bytes whatever the timing, and with one thread (`threads` 1, or a
// one-core machine) the caller runs both in turn with the same arithmetic.
#include <atomic>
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

  // Runs `first` here and `second` on the kept thread (or here, after `first`, if that thread
  // has not begun it); returns when both are done, rethrowing the first exception either threw.
  void run(const std::function<void()>& first, const std::function<void()>& second);
  bool parallel() const { return worker_.joinable(); }
  // How many `second` tasks the kept thread ran, and how many the caller took back.
  long long handed_over() const { return handed_over_; }
  long long taken_back() const { return taken_back_; }

 private:
  enum State : int { idle, posted, running };
  void work();

  std::mutex mutex_;
  std::condition_variable wake_, done_;
  std::atomic<int> state_{idle};
  const std::function<void()>* task_ = nullptr;
  std::exception_ptr error_;
  bool stop_ = false;
  long long handed_over_ = 0, taken_back_ = 0;
  std::thread worker_;
};

}  // namespace prostasim::fem
