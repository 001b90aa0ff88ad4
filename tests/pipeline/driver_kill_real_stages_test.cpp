// kill -9 of the driver while a real stage runs (mesh, then simulate), then a rerun: the case
// must end byte-identical to one built without interruption. A small case: the real prostate
// segmentation in ../shared/data/real meshed to a few thousand tetrahedra (skips when absent).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <set>
#include <thread>

#include "driver_support.hpp"
#include "test_paths.hpp"

namespace {
using namespace driver_test;
using nlohmann::json;

const char* kStages = "segment mesh materials simulate_indentation";

fs::path real_labels() {
  return prostasim::testing::shared_dir() / "data" / "real" / "msd_task05_prostate_mask_00.nii";
}

bool real_stages_built() {
  for (const char* stage : {"prostasim-segment", "prostasim-mesh", "prostasim-materials",
                            "prostasim-simulate"})
    if (!fs::exists(prostasim::testing::bin_dir() / stage)) return false;
  return true;
}

// A case of the real prostate segmentation with a small mesh, so the four stages take seconds.
void make_case(const fs::path& case_dir) {
  const auto made = run_shell(quote(prostasim_exe().string()) + " init " + quote(case_dir.string()) +
                              " --labels " + quote(real_labels().string()) + " --organs " +
                              quote((prostasim::testing::source_dir() / "data" / "label_tables" /
                                     "msd_task05_prostate.csv").string()));
  ASSERT_EQ(made.code, 0) << made.output;
  std::ofstream(case_dir / "pipeline.toml", std::ios::app)
      << "\n[stages.mesh.parameters]\ntarget_tets = 12000\n";
}

CommandResult run_driver(const fs::path& case_dir, const std::string& stages) {
  return run_shell(quote(prostasim_exe().string()) + " run -C " + quote(case_dir.string()) + " " +
                   stages);
}

// Values that record the run rather than the result: wall-clock times and peak memory.
bool records_the_run(const std::string& key) {
  for (const char* marker : {"timings", "time_s", "seconds", "peak_memory", "_ms",
                             "completed_at", "wall"})
    if (key.find(marker) != std::string::npos) return true;
  return false;
}

json without_run_records(const json& value) {
  if (value.is_object()) {
    json out = json::object();
    for (auto it = value.begin(); it != value.end(); ++it)
      if (!records_the_run(it.key())) out[it.key()] = without_run_records(*it);
    return out;
  }
  if (value.is_array()) {
    json out = json::array();
    for (const auto& item : value) out.push_back(without_run_records(item));
    return out;
  }
  return value;
}

// Every output file of the case (not the driver's own bookkeeping or logs): bytes, except that
// reports are compared without their wall-clock and memory records (which differ between any two
// uninterrupted runs too): JSON keys such as "timings" and "time_s", and the timing line of
// mesh_quality.txt.
std::map<std::string, std::string> outputs_of(const fs::path& case_dir) {
  std::map<std::string, std::string> files;
  for (const auto& entry : fs::recursive_directory_iterator(case_dir)) {
    if (!entry.is_regular_file()) continue;
    const std::string relative = fs::relative(entry.path(), case_dir).string();
    if (relative.rfind("logs/", 0) == 0 || relative.rfind(".prostasim/", 0) == 0 ||
        relative == "prostasim.lock.json" || relative == "pipeline.toml" ||
        relative.rfind("inputs/", 0) == 0)
      continue;
    std::string content = read_file(entry.path());
    if (entry.path().extension() == ".json") {
      const json parsed = json::parse(content, nullptr, false);
      if (!parsed.is_discarded()) content = without_run_records(parsed).dump(1);
    } else if (entry.path().extension() == ".txt") {
      // mesh_quality.txt's "meshing 10.50 s (trials ...); peak memory 56 MiB" line.
      std::istringstream lines(content);
      content.clear();
      for (std::string line; std::getline(lines, line);)
        if (line.find("peak memory") == std::string::npos) content += line + "\n";
    }
    files[relative] = content;
  }
  return files;
}

// Processes whose working folder is the case: the stages the driver started.
int processes_working_in(const fs::path& case_dir) {
  int count = 0;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator("/proc", ec)) {
    const std::string pid = entry.path().filename().string();
    if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
    const fs::path cwd = fs::read_symlink(entry.path() / "cwd", ec);
    if (!ec && cwd == case_dir) ++count;
  }
  return count;
}

TEST(DriverKill, KilledDuringMeshAndSimulateThenRerunEqualsUninterruptedRun) {
  if (!fs::exists(real_labels())) GTEST_SKIP() << "shared real data absent: " << real_labels();
  if (!real_stages_built()) GTEST_SKIP() << "the stage executables are not built";
  ScratchCase scratch("kill-real");
  const fs::path reference = fs::canonical(scratch.dir()) / "reference";
  const fs::path killed = fs::canonical(scratch.dir()) / "killed";
  make_case(reference);
  make_case(killed);
  const auto uninterrupted = run_driver(reference, kStages);
  ASSERT_EQ(uninterrupted.code, 0) << uninterrupted.output;

  for (const char* stage : {"mesh", "simulate_indentation"}) {
    SCOPED_TRACE(stage);
    const fs::path out = killed / "driver.out";
    const pid_t pid = ::fork();
    if (pid == 0) {
      std::FILE* f = std::freopen(out.c_str(), "w", stdout);
      if (f) ::dup2(::fileno(stdout), 2);
      ::execl(prostasim_exe().c_str(), "prostasim", "run", "-C", killed.c_str(), "segment", "mesh",
              "materials", "simulate_indentation", static_cast<char*>(nullptr));
      ::_exit(127);
    }
    const std::string running = std::string("prostasim: running ") + stage + " ";
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(300);
    while (read_file(out).find(running) == std::string::npos &&
           std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    ASSERT_NE(read_file(out).find(running), std::string::npos) << read_file(out);
    // Into the stage's work: its step 3 (the meshing, the time stepping) has begun ("[mesh] 3. ...",
    // "[simulate_indentation] [simulate] 3. ..."). A fixed delay after the start let a fast mesher
    // finish before the kill on an idle machine.
    const auto step_three_begun = [&] {
      const std::string text = read_file(out);
      const auto started = text.find(running);
      return started != std::string::npos && text.find("] 3. ", started) != std::string::npos;
    };
    while (!step_three_begun() && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    ASSERT_TRUE(step_three_begun()) << read_file(out);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << read_file(out);
    // The stage goes with its driver (parent-death signal); wait for it before the rerun.
    for (int i = 0; i < 500 && processes_working_in(killed) > 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    EXPECT_EQ(processes_working_in(killed), 0);
    const json lock = json::parse(read_file(killed / "prostasim.lock.json"), nullptr, false);
    EXPECT_FALSE(!lock.is_discarded() && lock["stages"].contains(stage))
        << stage << " recorded as done although it was killed";
  }
  const auto rerun = run_driver(killed, kStages);
  ASSERT_EQ(rerun.code, 0) << rerun.output;
  EXPECT_EQ(rerun.output.find("running segment "), std::string::npos) << "segment was done";
  const auto ours = outputs_of(killed);
  const auto theirs = outputs_of(reference);
  std::set<std::string> names;
  for (const auto& [name, content] : ours) names.insert(name);
  for (const auto& [name, content] : theirs) names.insert(name);
  for (const auto& name : names) {
    if (name == "driver.out") continue;
    ASSERT_TRUE(ours.count(name)) << name << " missing after the interrupted runs";
    ASSERT_TRUE(theirs.count(name)) << name << " left over by the interrupted runs";
    EXPECT_TRUE(ours.at(name) == theirs.at(name)) << name << " differs";
  }
  EXPECT_GE(names.size(), 8u);
}

}  // namespace
