// The driver's must-holds, tested through the real `prostasim` executable on a case whose
// stages are fake (tests/pipeline/fake_stages/fake_stage.sh): a -> b -> c, and a -> d.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "driver_support.hpp"

namespace {
using namespace driver_test;
using nlohmann::json;
using Runs = std::vector<std::string>;

const char* kChain = R"(use_defaults = false
bin_dir = "bin"

[stages.a]
executable = "fake-a"
outputs = { x = "x.txt" }
parameters = { size_mm = 4.5 }
args = ["--name", "a", "--out", "{out.x}", "--param", "size_mm={param.size_mm}"]

[stages.b]
executable = "fake-b"
inputs = { x = "x.txt", seed = "seed.txt" }
outputs = { y = "y.txt" }
parameters = { level = 1 }
args = ["--name", "b", "--in", "{in.x}", "--in", "{in.seed}", "--out", "{out.y}",
        "--param", "level={param.level}", ["--touch", "{param.started_file}"]]

[stages.c]
executable = "fake-c"
inputs = { y = "y.txt" }
outputs = { folder = "cdir" }
args = ["--name", "c", "--in", "{in.y}", "--out-dir", "{out.folder}"]

[stages.d]
executable = "fake-d"
inputs = { x = "x.txt" }
outputs = { z = "z.txt" }
args = ["--name", "d", "--in", "{in.x}", "--out", "{out.z}"]
)";

class DriverTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    scratch_ = std::make_unique<ScratchCase>(info->name());
    for (const char* name : {"fake-a", "fake-b", "fake-c", "fake-d"}) scratch_->add_executable(name);
    scratch_->write_pipeline(kChain);
    write_file(*scratch_ / "seed.txt", "seed 1\n");
  }
  const ScratchCase& scratch() const { return *scratch_; }
  void set_pipeline_text(const std::string& from, const std::string& to) {
    std::string text = read_file(scratch() / "pipeline.toml");
    const size_t at = text.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
    scratch().write_pipeline(text);
  }
  // First run of the whole chain, which must succeed.
  void build_all() {
    const auto result = scratch().prostasim("run");
    ASSERT_EQ(result.code, 0) << result.output;
    ASSERT_EQ(scratch().take_runs(), (Runs{"a", "b", "c", "d"}));
  }
  json lock() const { return json::parse(read_file(scratch() / "prostasim.lock.json")); }

  std::unique_ptr<ScratchCase> scratch_;
};

TEST_F(DriverTest, FirstRunBuildsAllInOrderAndPassesOutputThroughWithPrefix) {
  const auto result = scratch().prostasim("run");
  ASSERT_EQ(result.code, 0) << result.output;
  EXPECT_EQ(scratch().take_runs(), (Runs{"a", "b", "c", "d"}));
  EXPECT_NE(result.output.find("[a] fake a says hello on stderr"), std::string::npos);
  EXPECT_NE(result.output.find("[b] 1. Read 2 inputs"), std::string::npos);  // not "[b] [b] 1."
  EXPECT_EQ(result.output.find("[b] [b]"), std::string::npos);
  const json record = lock()["stages"]["b"];
  EXPECT_EQ(record["parameters"]["level"], 1);
  EXPECT_EQ(record["inputs"]["seed"]["sha256"].get<std::string>().size(), 64u);
  EXPECT_EQ(record["outputs"]["y.txt"].get<std::string>().size(), 64u);
  EXPECT_TRUE(fs::exists(scratch() / record["log"].get<std::string>()));
  EXPECT_TRUE(fs::exists(scratch() / "cdir" / "a.txt"));
}

TEST_F(DriverTest, NoOpRerunRunsNothing) {
  build_all();
  const std::string lock_before = read_file(scratch() / "prostasim.lock.json");
  const auto result = scratch().prostasim("run");
  ASSERT_EQ(result.code, 0) << result.output;
  EXPECT_TRUE(scratch().take_runs().empty());
  EXPECT_NE(result.output.find("0 ran, 4 up to date"), std::string::npos) << result.output;
  EXPECT_EQ(read_file(scratch() / "prostasim.lock.json"), lock_before);
}

TEST_F(DriverTest, ChangedParameterRerunsExactlyThatStageAndDownstream) {
  build_all();
  set_pipeline_text("parameters = { level = 1 }", "parameters = { level = 2 }");
  const auto status = scratch().prostasim("status");
  EXPECT_NE(status.output.find("parameter level changed 1 -> 2"), std::string::npos) << status.output;
  const auto result = scratch().prostasim("run");
  ASSERT_EQ(result.code, 0) << result.output;
  EXPECT_EQ(scratch().take_runs(), (Runs{"b", "c"}));  // not a (upstream), not d (independent)

  set_pipeline_text("parameters = { size_mm = 4.5 }", "parameters = { size_mm = 4.0 }");
  EXPECT_NE(scratch().prostasim("status").output.find("parameter size_mm changed 4.5 -> 4.0"),
            std::string::npos);
  ASSERT_EQ(scratch().prostasim("run").code, 0);
  EXPECT_EQ(scratch().take_runs(), (Runs{"a", "b", "c", "d"}));
}

TEST_F(DriverTest, TouchingFilesWithoutChangingThemRerunsNothing) {
  build_all();
  const auto later = fs::file_time_type::clock::now() + std::chrono::hours(1);
  for (const char* path : {"seed.txt", "x.txt", "y.txt", "z.txt", "cdir/a.txt", "bin/fake-b"})
    fs::last_write_time(scratch() / path, later);
  const auto status = scratch().prostasim("status");
  EXPECT_NE(status.output.find("0 of 4 stages stale"), std::string::npos) << status.output;
  const auto result = scratch().prostasim("run");
  ASSERT_EQ(result.code, 0) << result.output;
  EXPECT_TRUE(scratch().take_runs().empty());
}

TEST_F(DriverTest, ChangedInputContentRerunsItsReaders) {
  build_all();
  write_file(scratch() / "seed.txt", "seed 2\n");
  EXPECT_NE(scratch().prostasim("status").output.find("input seed.txt changed"), std::string::npos);
  ASSERT_EQ(scratch().prostasim("run").code, 0);
  EXPECT_EQ(scratch().take_runs(), (Runs{"b", "c"}));
}

TEST_F(DriverTest, DeletedOutputRerunsItsStage) {
  build_all();
  fs::remove(scratch() / "z.txt");
  const auto status = scratch().prostasim("status");
  EXPECT_NE(status.output.find("output z.txt missing"), std::string::npos) << status.output;
  ASSERT_EQ(scratch().prostasim("run").code, 0);
  EXPECT_EQ(scratch().take_runs(), (Runs{"d"}));
  EXPECT_TRUE(fs::exists(scratch() / "z.txt"));
}

TEST_F(DriverTest, ModifiedOutputRerunsItsStage) {
  build_all();
  write_file(scratch() / "cdir" / "a.txt", "edited by hand");
  EXPECT_NE(scratch().prostasim("status").output.find("output cdir was modified"), std::string::npos);
  ASSERT_EQ(scratch().prostasim("run").code, 0);
  EXPECT_EQ(scratch().take_runs(), (Runs{"c"}));
}

TEST_F(DriverTest, ChangedExecutableRerunsItAndOnlyWhatItsOutputChanges) {
  build_all();
  std::ofstream(scratch() / "bin" / "fake-b", std::ios::app) << "# a new build\n";
  const auto status = scratch().prostasim("status");
  EXPECT_NE(status.output.find("executable fake-b changed"), std::string::npos) << status.output;
  ASSERT_EQ(scratch().prostasim("run").code, 0);
  // b reran and wrote the same y.txt, so c (content-hashed inputs) is still up to date.
  EXPECT_EQ(scratch().take_runs(), (Runs{"b"}));
}

TEST_F(DriverTest, NamedStageBuildsOnlyItAndWhatItNeeds) {
  const auto result = scratch().prostasim("run d");
  ASSERT_EQ(result.code, 0) << result.output;
  EXPECT_EQ(scratch().take_runs(), (Runs{"a", "d"}));
  ASSERT_EQ(scratch().prostasim("run d --force").code, 0);
  EXPECT_EQ(scratch().take_runs(), (Runs{"d"}));
}

TEST_F(DriverTest, DryRunSaysWhatAndWhyAndRunsNothing) {
  build_all();
  set_pipeline_text("parameters = { level = 1 }", "parameters = { level = 3 }");
  const auto result = scratch().prostasim("run --dry-run");
  ASSERT_EQ(result.code, 0) << result.output;
  EXPECT_TRUE(scratch().take_runs().empty());
  EXPECT_NE(result.output.find("b: would run (parameter level changed 1 -> 3)"), std::string::npos)
      << result.output;
  EXPECT_NE(result.output.find("c: would run (upstream stage b will rerun)"), std::string::npos);
  EXPECT_NE(result.output.find("d: up to date"), std::string::npos);
}

TEST_F(DriverTest, FailingStageStopsDependentsIndependentOnesFinishNothingHalfWrittenCounts) {
  const auto result = scratch().prostasim("run", "FAKE_FAIL=b");
  EXPECT_EQ(result.code, 1) << result.output;
  EXPECT_EQ(scratch().take_runs(), (Runs{"a", "b", "d"}));
  EXPECT_NE(result.output.find("stage b failed: exit code 3, bad input; see "), std::string::npos)
      << result.output;
  EXPECT_NE(result.output.find("stage c not run: it needs b"), std::string::npos);
  EXPECT_FALSE(fs::exists(scratch() / "y.txt"));
  EXPECT_TRUE(fs::exists(scratch() / "z.txt"));
  EXPECT_FALSE(lock()["stages"].contains("b"));
  for (const auto& entry : fs::directory_iterator(scratch().dir()))  // its temporaries are gone
    EXPECT_EQ(entry.path().filename().string().find(".y.txt.tmp"), std::string::npos);
  const size_t log_at = result.output.find("see ", result.output.find("stage b failed"));
  const std::string log = result.output.substr(log_at + 4, result.output.find('\n', log_at) - log_at - 4);
  EXPECT_NE(read_file(log).find("failing as asked"), std::string::npos) << log;

  const auto retry = scratch().prostasim("run");
  ASSERT_EQ(retry.code, 0) << retry.output;
  EXPECT_EQ(scratch().take_runs(), (Runs{"b", "c"}));
}

TEST_F(DriverTest, FailedStageIsRecordedAsFailedWithExitCodeLogAndReason) {
  const auto result = scratch().prostasim("run", "FAKE_FAIL=b");
  ASSERT_EQ(result.code, 1) << result.output;
  const json failure = lock()["failures"]["b"];
  EXPECT_EQ(failure["exit_code"], 3) << lock().dump(2);
  EXPECT_EQ(failure["exit"], "exit code 3, bad input");
  EXPECT_EQ(failure["reason"], "fake_stage b: failing as asked");  // the log's last error line
  EXPECT_NE(read_file(scratch() / failure["log"].get<std::string>()).find("failing as asked"),
            std::string::npos);
  EXPECT_NE(result.output.find("b: fake_stage b: failing as asked"), std::string::npos) << result.output;

  const auto status = scratch().prostasim("status");
  const std::string b_line = status.output.substr(status.output.find("\nb "), 400);
  EXPECT_NE(b_line.find("stale: last run failed: exit code 3, bad input: fake_stage b: failing as "
                        "asked; log " + failure["log"].get<std::string>()),
            std::string::npos) << status.output;
  EXPECT_EQ(b_line.substr(0, b_line.find('\n', 1)).find("never run"), std::string::npos) << status.output;
  const json status_json = json::parse(scratch().prostasim("status --json").output);
  EXPECT_EQ(status_json["b"]["reasons"][0].get<std::string>().rfind("last run failed: exit code 3", 0), 0u);

  const auto report = scratch().prostasim("report");
  ASSERT_EQ(report.code, 0) << report.output;
  const std::string page = read_file(scratch() / "report.html");
  EXPECT_NE(page.find("failed on its last run (exit code 3, bad input: fake_stage b: failing as asked)"),
            std::string::npos);
  EXPECT_NE(page.find(failure["log"].get<std::string>() + "\""), std::string::npos);  // a link to its log

  // A later success clears the failure.
  ASSERT_EQ(scratch().prostasim("run").code, 0);
  EXPECT_FALSE(lock()["failures"].contains("b")) << lock().dump(2);
  EXPECT_NE(scratch().prostasim("status").output.find("0 of 4 stages stale"), std::string::npos);
}

TEST_F(DriverTest, StageExitingZeroWithoutItsOutputIsAFailure) {
  set_pipeline_text(R"(args = ["--name", "d", "--in", "{in.x}", "--out", "{out.z}"])",
                    R"(args = ["--name", "d", "--in", "{in.x}"])");
  const auto result = scratch().prostasim("run");
  EXPECT_EQ(result.code, 1);
  EXPECT_NE(result.output.find("exit code 0 but output z.txt was not written"), std::string::npos)
      << result.output;
  EXPECT_FALSE(lock()["stages"].contains("d"));
}

TEST_F(DriverTest, ForcedRerunThatDiffersOnlyInRunTimeFiguresLeavesDownstreamUpToDate) {
  // A stage like the solver's: its JSON report holds wall-clock timings and peak memory, which
  // differ on every run, beside the results, which do not.
  write_file(scratch() / "bin" / "timed-stage", R"(#!/bin/bash
set -eu
echo sim >> runs.log
mkdir -p results
n=$(date +%N)
printf '{"max_displacement_mm": %s, "time_s": [0.0, 0.5], "wall_s": 1.%s,
 "timings": {"solve_s": 0.%s, "peak_memory_mib": %s}, "stages": [{"name": "solve", "seconds": 0.%s}],
 "mesh": {"time_s": {"refine": 0.%s}}, "peak_memory_mib": %s}\n' "$1" "$n" "$n" "1${n:0:3}" "$n" "$n" "1${n:0:3}" \
  > results/.summary.json.tmp && mv results/.summary.json.tmp results/summary.json
)");
  fs::permissions(scratch() / "bin" / "timed-stage", fs::perms::owner_all, fs::perm_options::add);
  scratch().write_pipeline(R"(use_defaults = false
bin_dir = "bin"
[stages.sim]
executable = "timed-stage"
outputs = { results = "results" }
parameters = { displacement_mm = 1.5 }
args = ["{param.displacement_mm}"]
[stages.compare]
executable = "fake-b"
inputs = { results = "results/summary.json" }
outputs = { y = "y.txt" }
args = ["--name", "compare", "--in", "{in.results}", "--out", "{out.y}"]
)");
  ASSERT_EQ(scratch().prostasim("run").code, 0);
  EXPECT_EQ(scratch().take_runs(), (Runs{"sim", "compare"}));
  const std::string first = read_file(scratch() / "results" / "summary.json");

  const auto forced = scratch().prostasim("run sim --force");
  ASSERT_EQ(forced.code, 0) << forced.output;
  EXPECT_EQ(scratch().take_runs(), (Runs{"sim"}));  // compare stays up to date
  EXPECT_NE(read_file(scratch() / "results" / "summary.json"), first);  // the bytes did change
  const auto status = scratch().prostasim("status");
  EXPECT_NE(status.output.find("0 of 2 stages stale"), std::string::npos) << status.output;

  // A changed result (not a timing) still reaches downstream.
  set_pipeline_text("displacement_mm = 1.5", "displacement_mm = 2.5");
  ASSERT_EQ(scratch().prostasim("run").code, 0);
  EXPECT_EQ(scratch().take_runs(), (Runs{"sim", "compare"}));
}

// The reference an interrupted run must reproduce: the same case built without interruption.
std::map<std::string, std::string> outputs_of(const ScratchCase& scratch) {
  std::map<std::string, std::string> files;
  for (const char* path : {"x.txt", "y.txt", "z.txt", "cdir/a.txt", "cdir/b.txt"})
    files[path] = read_file(scratch / path);
  return files;
}

TEST_F(DriverTest, StageKilledMidWriteIsRedoneAndResultEqualsUninterruptedRun) {
  ScratchCase reference("reference-for-kill");
  for (const char* name : {"fake-a", "fake-b", "fake-c", "fake-d"}) reference.add_executable(name);
  reference.write_pipeline(kChain);
  write_file(reference / "seed.txt", "seed 1\n");
  ASSERT_EQ(reference.prostasim("run").code, 0);

  BackgroundDriver driver(scratch(), {"run"},
                          {{"FAKE_HANG", "b"}, {"FAKE_HANG_READY", (scratch() / "hang.ready").string()}});
  ASSERT_TRUE(wait_for_file(scratch() / "hang.ready", 20)) << driver.output();
  const pid_t stage_pid = std::stoi(read_file(scratch() / "hang.ready"));
  EXPECT_EQ(read_file(scratch() / "y.txt"), "half of b");  // mid-write
  ::kill(stage_pid, SIGKILL);
  EXPECT_EQ(driver.wait(), 1);
  EXPECT_NE(driver.output().find("stage b FAILED (killed by signal 9"), std::string::npos)
      << driver.output();
  EXPECT_FALSE(lock()["stages"].contains("b"));

  const auto status = scratch().prostasim("status");
  EXPECT_NE(status.output.find("b                      stale"), std::string::npos) << status.output;
  scratch().take_runs();
  ASSERT_EQ(scratch().prostasim("run").code, 0);
  EXPECT_EQ(scratch().take_runs(), (Runs{"b", "c"}));
  EXPECT_EQ(outputs_of(scratch()), outputs_of(reference));
}

TEST_F(DriverTest, InterruptedDriverStopsItsStagesAndLeavesLockConsistent) {
  build_all();
  set_pipeline_text("parameters = { level = 1 }", "parameters = { level = 2 }");
  const json lock_before = lock();
  BackgroundDriver driver(scratch(), {"run"},
                          {{"FAKE_HANG", "b"}, {"FAKE_HANG_READY", (scratch() / "hang.ready").string()}});
  ASSERT_TRUE(wait_for_file(scratch() / "hang.ready", 20)) << driver.output();
  const pid_t stage_pid = std::stoi(read_file(scratch() / "hang.ready"));
  driver.signal(SIGINT);
  EXPECT_EQ(driver.wait(), 130) << driver.output();
  EXPECT_NE(driver.output().find("b interrupted; nothing recorded for it"), std::string::npos);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_FALSE(process_alive(stage_pid));  // the signal reached the stage
  EXPECT_EQ(lock(), lock_before);          // valid JSON, b still described by its last good run

  scratch().take_runs();
  const auto resumed = scratch().prostasim("run");
  ASSERT_EQ(resumed.code, 0) << resumed.output;
  EXPECT_EQ(scratch().take_runs(), (Runs{"b", "c"}));
  EXPECT_EQ(lock()["stages"]["b"]["parameters"]["level"], 2);
}

TEST_F(DriverTest, DamagedLockAndHashCacheEntriesCountAsNeverRunNotAsATypeError) {
  build_all();
  json damaged = lock();
  damaged["stages"]["b"]["parameters"] = "level=1";           // not an object
  damaged["stages"]["c"]["inputs"]["y"]["sha256"] = 42;        // not a digest string
  damaged["failures"]["d"] = {{"exit", 3}, {"reason", "x"}};   // exit is text in a failure
  write_file(scratch() / "prostasim.lock.json", damaged.dump());
  // Digests are cached only for files older than 2 s, so write the damaged cache by hand.
  const json cache = {{"version", 2},
                      {"files",
                       {{(scratch() / "x.txt").string(), {{"size", "big"}, {"mtime_ns", 1}, {"inode", 1}, {"sha256", 5}}},
                        {"/nowhere", 7}}}};
  fs::create_directories(scratch() / ".prostasim");
  write_file(scratch() / ".prostasim" / "hash_cache.json", cache.dump());

  const auto status = scratch().prostasim("status");
  EXPECT_EQ(status.output.find("internal failure"), std::string::npos) << status.output;
  const auto result = scratch().prostasim("run");
  ASSERT_EQ(result.code, 0) << result.output;
  EXPECT_NE(result.output.find("prostasim.lock.json: ignored the record of stage b (parameters is not an object)"),
            std::string::npos) << result.output;
  EXPECT_NE(result.output.find("the record of stage c (input y is not {path, sha256})"), std::string::npos)
      << result.output;
  EXPECT_NE(result.output.find("the failure of stage d (exit is not a string)"), std::string::npos) << result.output;
  // b and c count as never run and rerun; d follows its changed inputs only if they changed.
  const Runs runs = scratch().take_runs();
  EXPECT_EQ(std::count(runs.begin(), runs.end(), "b"), 1) << ::testing::PrintToString(runs);
  EXPECT_EQ(std::count(runs.begin(), runs.end(), "c"), 1) << ::testing::PrintToString(runs);
  EXPECT_EQ(std::count(runs.begin(), runs.end(), "a"), 0) << ::testing::PrintToString(runs);
  // The lock written afterwards is whole again: a second run has nothing to do.
  const auto again = scratch().prostasim("run");
  ASSERT_EQ(again.code, 0) << again.output;
  EXPECT_TRUE(scratch().take_runs().empty()) << again.output;
  EXPECT_EQ(again.output.find("ignored"), std::string::npos) << again.output;
}

TEST_F(DriverTest, SecondDriverOnTheSameCaseRefusesAndChangesNothing) {
  BackgroundDriver first(scratch(), {"run"},
                         {{"FAKE_HANG", "b"}, {"FAKE_HANG_READY", (scratch() / "hang.ready").string()}});
  ASSERT_TRUE(wait_for_file(scratch() / "hang.ready", 20)) << first.output();
  const std::string lock_before = read_file(scratch() / "prostasim.lock.json");
  const auto second = scratch().prostasim("run");
  EXPECT_EQ(second.code, 4) << second.output;
  EXPECT_NE(second.output.find("another prostasim is working on case"), std::string::npos);
  EXPECT_EQ(scratch().prostasim("clean").code, 4);
  EXPECT_EQ(read_file(scratch() / "prostasim.lock.json"), lock_before);
  first.signal(SIGTERM);
  EXPECT_EQ(first.wait(), 143);
  EXPECT_EQ(scratch().prostasim("run").code, 0);  // the lock went with the first driver
}

TEST_F(DriverTest, CycleIsAClearErrorBeforeAnythingRuns) {
  set_pipeline_text(R"(outputs = { x = "x.txt" })", R"(outputs = { x = "x.txt" }
inputs = { z = "z.txt" })");
  const auto result = scratch().prostasim("run");
  EXPECT_EQ(result.code, 3);
  EXPECT_NE(result.output.find("the stages form a cycle: a -> d -> a"), std::string::npos)
      << result.output;
  EXPECT_TRUE(scratch().take_runs().empty());
  EXPECT_FALSE(fs::exists(scratch() / "prostasim.lock.json"));
}

TEST_F(DriverTest, UndeclaredInputIsAClearErrorBeforeAnythingRuns) {
  set_pipeline_text(R"(seed = "seed.txt")", R"(seed = "sede.txt")");
  const auto result = scratch().prostasim("run");
  EXPECT_EQ(result.code, 3);
  EXPECT_NE(result.output.find("stage b: undeclared input seed = \"sede.txt\""), std::string::npos)
      << result.output;
  EXPECT_TRUE(scratch().take_runs().empty());
}

TEST_F(DriverTest, UnknownTemplateNameIsAClearErrorBeforeAnythingRuns) {
  set_pipeline_text(R"("--in", "{in.seed}")", R"("--in", "{in.sed}")");
  const auto result = scratch().prostasim("run");
  EXPECT_EQ(result.code, 3);
  EXPECT_NE(result.output.find("stage b: its args name input sed"), std::string::npos) << result.output;
  EXPECT_TRUE(scratch().take_runs().empty());
}

TEST_F(DriverTest, TwoJobsRunIndependentStagesConcurrently) {
  // Each stage waits for the other to have started: only a concurrent run can finish both.
  scratch().write_pipeline(R"(use_defaults = false
bin_dir = "bin"
[stages.left]
executable = "fake-a"
outputs = { out = "left.txt" }
args = ["--name", "left", "--touch", "left.started", "--wait-for", "right.started", "--out", "{out.out}"]
[stages.right]
executable = "fake-b"
outputs = { out = "right.txt" }
args = ["--name", "right", "--touch", "right.started", "--wait-for", "left.started", "--out", "{out.out}"]
)");
  const auto serial = scratch().prostasim("run -j 1", "FAKE_WAIT_S=1");
  EXPECT_EQ(serial.code, 1) << serial.output;  // the check can fail: one at a time deadlocks
  fs::remove(scratch() / "left.started");
  fs::remove(scratch() / "right.started");
  const auto parallel = scratch().prostasim("run -j 2 --force", "FAKE_WAIT_S=10");
  EXPECT_EQ(parallel.code, 0) << parallel.output;
  EXPECT_TRUE(fs::exists(scratch() / "left.txt"));
  EXPECT_TRUE(fs::exists(scratch() / "right.txt"));
}

TEST_F(DriverTest, CleanRemovesOutputsKeepsLogsAndMakesTheStageStale) {
  build_all();
  const auto result = scratch().prostasim("clean c");
  ASSERT_EQ(result.code, 0) << result.output;
  EXPECT_FALSE(fs::exists(scratch() / "cdir"));
  EXPECT_TRUE(fs::exists(scratch() / "y.txt"));
  EXPECT_FALSE(fs::is_empty(scratch() / "logs"));
  EXPECT_NE(scratch().prostasim("status").output.find("c                      stale: never run"),
            std::string::npos);
  ASSERT_EQ(scratch().prostasim("run").code, 0);
  EXPECT_EQ(scratch().take_runs(), (Runs{"c"}));
}

TEST_F(DriverTest, CaseFileOverridesDefaultsKeyByKeyAndOptionalArgsDrop) {
  // b's optional group ["--touch", "{param.started_file}"] appears only once the parameter exists.
  auto dry = scratch().prostasim("run -n b");
  EXPECT_EQ(dry.output.find("--touch"), std::string::npos) << dry.output;
  set_pipeline_text("parameters = { level = 1 }", "parameters = { level = 1, started_file = \"b.go\" }");
  dry = scratch().prostasim("run -n b");
  EXPECT_NE(dry.output.find("--touch b.go"), std::string::npos) << dry.output;
}

TEST_F(DriverTest, ExportedMakefileIsAcceptedByMakeAndBuildsTheSameFiles) {
  ASSERT_EQ(scratch().prostasim("export --format make").code, 0);
  const auto dry = run_shell("make -n -C " + quote(scratch().dir().string()) + " -f prostasim.mk");
  ASSERT_EQ(dry.code, 0) << dry.output;
  EXPECT_NE(dry.output.find("fake-b --name b --in x.txt --in seed.txt --out y.txt"), std::string::npos)
      << dry.output;
  EXPECT_TRUE(scratch().take_runs().empty());  // make -n ran nothing
  const auto real = run_shell("make -s -j 2 -C " + quote(scratch().dir().string()) + " -f prostasim.mk");
  ASSERT_EQ(real.code, 0) << real.output;
  const auto made = outputs_of(scratch());
  auto runs = scratch().take_runs();
  std::sort(runs.begin(), runs.end());
  EXPECT_EQ(runs, (Runs{"a", "b", "c", "d"}));
  const auto again = run_shell("make -q -C " + quote(scratch().dir().string()) + " -f prostasim.mk");
  EXPECT_EQ(again.code, 0) << "make thinks something is still out of date: " << again.output;
  // A changed parameter, re-exported, reruns that stage and what follows under make too.
  set_pipeline_text("parameters = { level = 1 }", "parameters = { level = 2 }");
  ASSERT_EQ(scratch().prostasim("export --format make").code, 0);
  ASSERT_EQ(run_shell("make -s -C " + quote(scratch().dir().string()) + " -f prostasim.mk").code, 0);
  EXPECT_EQ(scratch().take_runs(), (Runs{"b", "c"}));
  set_pipeline_text("parameters = { level = 2 }", "parameters = { level = 1 }");
  ASSERT_EQ(scratch().prostasim("export --format make").code, 0);
  ASSERT_EQ(run_shell("make -s -C " + quote(scratch().dir().string()) + " -f prostasim.mk").code, 0);
  scratch().take_runs();
  // prostasim builds the same files.
  for (const char* path : {"x.txt", "y.txt", "z.txt", "cdir"}) fs::remove_all(scratch() / path);
  ASSERT_EQ(scratch().prostasim("run").code, 0);
  EXPECT_EQ(outputs_of(scratch()), made);
}

TEST_F(DriverTest, ExportedSnakefileIsAcceptedBySnakemakeDryRun) {
  if (run_shell("snakemake --version").code != 0)
    GTEST_SKIP() << "snakemake is not installed (apt-get install snakemake)";
  ASSERT_EQ(scratch().prostasim("export --format snakemake").code, 0);
  const auto dry = run_shell("cd " + quote(scratch().dir().string()) +
                             " && snakemake -n -s Snakefile -d . -j 1");
  ASSERT_EQ(dry.code, 0) << dry.output << "\n" << read_file(scratch() / "Snakefile");
  // Snakemake would set OPENBLAS_NUM_THREADS=1 in each job; the caller's 3 must reach the stages,
  // as under `prostasim run`.
  const auto real = run_shell("cd " + quote(scratch().dir().string()) +
                              " && OPENBLAS_NUM_THREADS=3 snakemake -s Snakefile -d . -j 2");
  ASSERT_EQ(real.code, 0) << real.output;
  auto runs = scratch().take_runs();
  std::sort(runs.begin(), runs.end());
  EXPECT_EQ(runs, (Runs{"a", "b", "c", "d"}));
  EXPECT_NE(read_file(scratch() / "logs" / "b.snakemake.log").find("OPENBLAS_NUM_THREADS=3"), std::string::npos)
      << read_file(scratch() / "logs" / "b.snakemake.log");
  // Its runs are in the lock: status agrees, and `prostasim run` has nothing to do.
  const auto status = scratch().prostasim("status");
  EXPECT_NE(status.output.find("0 of 4 stages stale"), std::string::npos) << status.output;
  EXPECT_EQ(lock()["stages"]["b"]["log"], "logs/b.snakemake.log");
  const auto after = scratch().prostasim("run");
  ASSERT_EQ(after.code, 0) << after.output;
  EXPECT_TRUE(scratch().take_runs().empty()) << after.output;
  // Its params rerun trigger notices a changed parameter after a re-export.
  set_pipeline_text("parameters = { level = 1 }", "parameters = { level = 2 }");
  ASSERT_EQ(scratch().prostasim("export --format snakemake").code, 0);
  const auto changed = run_shell("cd " + quote(scratch().dir().string()) + " && snakemake -n -s Snakefile -d . -j 1");
  EXPECT_NE(changed.output.find("Params have changed"), std::string::npos) << changed.output;
  EXPECT_EQ(changed.output.find("rule a:"), std::string::npos) << changed.output;
  // A job that fails is recorded as failed, as under `prostasim run`.
  const auto failing = run_shell("cd " + quote(scratch().dir().string()) +
                                 " && FAKE_FAIL=d snakemake -s Snakefile -d . -j 1 --forcerun d");
  EXPECT_NE(failing.code, 0) << failing.output;
  EXPECT_EQ(lock()["failures"]["d"]["exit_code"], 3) << lock().dump(2);
  EXPECT_EQ(lock()["failures"]["d"]["reason"], "fake_stage d: failing as asked");
  EXPECT_NE(scratch().prostasim("status").output.find("d                      stale: last run failed: exit code 3"),
            std::string::npos);
}

}  // namespace
