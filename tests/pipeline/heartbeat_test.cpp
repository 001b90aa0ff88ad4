#include <gtest/gtest.h>

#include <chrono>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "prostasim/pipeline/heartbeat.hpp"

using namespace prostasim;

namespace {
struct Lines {
  std::mutex mutex;
  std::vector<std::string> seen;
  pipeline::ProgressFunction function() {
    return [this](const std::string& line) {
      std::lock_guard<std::mutex> lock(mutex);
      seen.push_back(line);
    };
  }
  std::size_t count_starting(const std::string& prefix) {
    std::lock_guard<std::mutex> lock(mutex);
    std::size_t n = 0;
    for (const auto& l : seen) n += l.rfind(prefix, 0) == 0;
    return n;
  }
};
const auto still = [](double seconds) { return "still " + std::to_string(seconds); };
}  // namespace

TEST(Heartbeat, ASilentCallGetsALineAfterEachPeriodOfSilence) {
  Lines lines;
  {
    const pipeline::Heartbeat beat(lines.function(), still, 0.05);
    std::this_thread::sleep_for(std::chrono::milliseconds(600));
  }
  // 600 ms of silence at a 50 ms period: about 11 lines (fewer on a busy machine, never more).
  EXPECT_GE(lines.count_starting("still "), 3u);
  EXPECT_LE(lines.count_starting("still "), 12u);
}

TEST(Heartbeat, LinesSentThroughItResetTheSilence) {
  Lines lines;
  {
    const pipeline::Heartbeat beat(lines.function(), still, 2.0);
    for (int i = 0; i < 10; ++i) {
      beat.progress()("work " + std::to_string(i));
      std::this_thread::sleep_for(std::chrono::milliseconds(30));
    }
  }
  EXPECT_EQ(lines.count_starting("work "), 10u);
  // Never 2 s without a line: the watcher had nothing to add.
  EXPECT_EQ(lines.count_starting("still "), 0u);
}

TEST(Heartbeat, WithoutAProgressFunctionItDoesNothing) {
  const pipeline::Heartbeat beat(pipeline::ProgressFunction{}, still, 0.01);
  EXPECT_FALSE(beat.progress());
}

TEST(Heartbeat, EndsAtOnceWhenItsCallEnds) {
  Lines lines;
  const auto start = std::chrono::steady_clock::now();
  { const pipeline::Heartbeat beat(lines.function(), still, 30.0); }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 1.0);
  EXPECT_EQ(lines.count_starting("still "), 0u);
}
