// TaskPair: both tasks run exactly once per call, on two threads or on one, whether the kept
// thread or the caller runs the second, and an exception in either reaches the caller.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>

#include "prostasim/fem/task_pair.hpp"

namespace prostasim::fem {
namespace {

TEST(TaskPairTest, RunsEachTaskOnceWhoeverRunsTheSecond) {
  for (int threads : {1, 2}) {
    TaskPair pair(threads);
    int first = 0, second = 0;
    for (int k = 0; k < 2000; ++k) {
      // Every 100th call the caller's task is slow, so the kept thread surely begins the second.
      const bool slow = k % 100 == 0;
      pair.run(
          [&] {
            ++first;
            if (slow) std::this_thread::sleep_for(std::chrono::milliseconds(2));
          },
          [&] { ++second; });
      ASSERT_EQ(first, k + 1);
      ASSERT_EQ(second, k + 1);
    }
    EXPECT_EQ(pair.handed_over() + pair.taken_back(), pair.parallel() ? 2000 : 0);
  }
}

TEST(TaskPairTest, ExceptionsReachTheCaller) {
  TaskPair pair(2);
  EXPECT_THROW(pair.run([] {}, [] { throw std::runtime_error("second"); }), std::runtime_error);
  EXPECT_THROW(pair.run([] { throw std::runtime_error("first"); }, [] {}), std::runtime_error);
  int runs = 0;
  pair.run([&] { ++runs; }, [&] { ++runs; });  // still usable
  EXPECT_EQ(runs, 2);
}

}  // namespace
}  // namespace prostasim::fem
