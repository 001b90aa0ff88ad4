// `prostasim init`, the default pipeline in data/pipeline/default.toml, and `prostasim report`.
#include <gtest/gtest.h>

#include "driver_support.hpp"
#include "prostasim/pipeline/hashing.hpp"
#include "test_paths.hpp"

namespace {
using namespace driver_test;

// A bin folder with a do-nothing executable for every stage the default pipeline names, so the
// graph, the command lines and the exports can be checked before the real stages all exist.
fs::path placeholder_bin(const ScratchCase& scratch) {
  const fs::path bin = scratch / "placeholder-bin";
  for (const char* name : {"prostasim-phantom", "prostasim-segment", "prostasim-surface",
                           "prostasim-mesh", "prostasim-materials", "prostasim-simulate",
                           "prostasim-twin", "prostasim-compare", "prostasim-diagnose",
                           "prostasim"}) {
    write_file(bin / name, "#!/bin/sh\nexit 0\n");
    fs::permissions(bin / name, fs::perms::owner_all);
  }
  return bin;
}

std::string prostasim_cmd(const std::string& args) {
  return quote(prostasim_exe().string()) + " " + args;
}

TEST(DriverInit, PhantomCaseRunsTheDefaultChainInDependencyOrder) {
  ScratchCase scratch("init-phantom");
  const fs::path case_dir = scratch / "case";
  const auto made = run_shell(prostasim_cmd("init " + quote(case_dir.string()) + " --phantom --seed 3"));
  ASSERT_EQ(made.code, 0) << made.output;
  EXPECT_NE(read_file(case_dir / "pipeline.toml").find("seed = 3"), std::string::npos);
  const std::string bin = quote(placeholder_bin(scratch).string());

  const auto dry = run_shell(prostasim_cmd("run -n -C " + quote(case_dir.string()) + " --bin-dir " + bin));
  ASSERT_EQ(dry.code, 0) << dry.output;
  // Stages whose programs are not finished yet are off in the defaults (enabled = false).
  EXPECT_NE(dry.output.find("13 of 13 stages would run"), std::string::npos) << dry.output;
  auto at = [&](const std::string& what) { return dry.output.find(what); };
  EXPECT_LT(at("phantom: would run"), at("segment: would run"));
  EXPECT_LT(at("segment: would run"), at("mesh: would run"));
  EXPECT_LT(at("mesh: would run"), at("materials: would run"));
  EXPECT_LT(at("materials: would run"), at("simulate_indentation: would run"));
  EXPECT_LT(at("simulate_indentation: would run"), at("compare_indentation: would run"));
  EXPECT_LT(at("materials: would run"), at("twin: would run"));
  EXPECT_LT(at("twin: would run"), at("compare_indentation: would run"));
  EXPECT_LT(at("twin: would run"), at("diagnose: would run"));
  EXPECT_NE(at("prostasim-phantom --out-dir phantom --seed 3"), std::string::npos) << dry.output;
  EXPECT_NE(at("--target-tets 35000"), std::string::npos) << dry.output;
  // The mesh stage chooses its facet criteria from the input: the defaults set none.
  EXPECT_EQ(at("--facet-size-mm"), std::string::npos) << dry.output;
  EXPECT_NE(at("--markers phantom/markers.csv"), std::string::npos);

  // The exported graph is accepted by make's own dry run.
  ASSERT_EQ(run_shell(prostasim_cmd("export -C " + quote(case_dir.string()) + " --bin-dir " + bin)).code, 0);
  const auto make = run_shell("make -n -C " + quote(case_dir.string()) + " -f prostasim.mk");
  ASSERT_EQ(make.code, 0) << make.output;
  EXPECT_NE(make.output.find("prostasim-twin --model model/model.json"), std::string::npos) << make.output;
  if (run_shell("snakemake --version").code == 0) {
    ASSERT_EQ(run_shell(prostasim_cmd("export --format snakemake -C " + quote(case_dir.string()) +
                                      " --bin-dir " + bin)).code, 0);
    const auto snake = run_shell("cd " + quote(case_dir.string()) + " && snakemake -n -s Snakefile -d . -j 1");
    ASSERT_EQ(snake.code, 0) << snake.output;
    EXPECT_NE(snake.output.find("compare_indentation"), std::string::npos) << snake.output;
  }

  const auto again = run_shell(prostasim_cmd("init " + quote(case_dir.string()) + " --phantom"));
  EXPECT_EQ(again.code, 3);
  EXPECT_NE(again.output.find("already exists; use --force"), std::string::npos);
}

TEST(DriverInit, UserSegmentationCaseCopiesInputsAndSkipsPhantomStages) {
  const fs::path labels = prostasim::testing::shared_dir() / "data/real/msd_task05_prostate_mask_00.nii";
  if (!fs::exists(labels)) GTEST_SKIP() << "shared real data absent: " << labels;
  ScratchCase scratch("init-labels");
  const fs::path case_dir = scratch / "case";
  const fs::path table = prostasim::testing::source_dir() / "data/label_tables/msd_task05_prostate.csv";
  const auto made = run_shell(prostasim_cmd("init " + quote(case_dir.string()) + " --labels " +
                                            quote(labels.string()) + " --label-table " + quote(table.string())));
  ASSERT_EQ(made.code, 0) << made.output;
  EXPECT_EQ(made.output.find("deprecated"), std::string::npos) << made.output;
  EXPECT_EQ(prostasim::pipeline::sha256_file_hex(case_dir / "input/labels.nii"), prostasim::pipeline::sha256_file_hex(labels));
  EXPECT_EQ(read_file(case_dir / "input/label_table.csv"), read_file(table));

  const std::string bin = quote(placeholder_bin(scratch).string());
  const auto status = run_shell(prostasim_cmd("status -C " + quote(case_dir.string()) + " --bin-dir " + bin));
  ASSERT_EQ(status.code, 0) << status.output;
  EXPECT_NE(status.output.find("phantom                disabled"), std::string::npos) << status.output;
  EXPECT_NE(status.output.find("diagnose               disabled"), std::string::npos);
  EXPECT_NE(status.output.find("diagnose_insertion     disabled"), std::string::npos) << status.output;
  const auto dry = run_shell(prostasim_cmd("run -n -C " + quote(case_dir.string()) + " --bin-dir " + bin));
  ASSERT_EQ(dry.code, 0) << dry.output;
  EXPECT_NE(dry.output.find("--labels input/labels.nii --label-table input/label_table.csv"), std::string::npos)
      << dry.output;
  EXPECT_NE(dry.output.find("simulate_indentation: would run"), std::string::npos);
  EXPECT_EQ(dry.output.find("--phantom"), std::string::npos);  // no phantom.json in a user's case
  EXPECT_EQ(dry.output.find("--markers"), std::string::npos);  // the optional group dropped

  const auto missing = run_shell(prostasim_cmd("init " + quote((scratch / "other").string()) +
                                               " --labels /no/such.nii.gz --organs " + quote(table.string())));
  EXPECT_EQ(missing.code, 3);
  EXPECT_NE(missing.output.find("/no/such.nii.gz: no such file"), std::string::npos) << missing.output;
  // The old name of --label-table still works, with a warning naming the new one.
  EXPECT_NE(missing.output.find("init --organs is deprecated (every stage's --organs is the organ table); "
                                "use --label-table"),
            std::string::npos) << missing.output;
  const auto twice = run_shell(prostasim_cmd("init " + quote((scratch / "other").string()) + " --labels " +
                                             quote(labels.string()) + " --organs a.csv --label-table b.csv"));
  EXPECT_EQ(twice.code, 3) << twice.output;
  EXPECT_NE(twice.output.find("give the label table once, with --label-table"), std::string::npos) << twice.output;
}

TEST(DriverReport, SummaryWarningsAssetsAndEveryJsonFileOfTheCase) {
  ScratchCase scratch("report");
  scratch.add_executable("fake-a");
  scratch.add_executable("fake-b");
  scratch.write_pipeline(R"(use_defaults = false
bin_dir = "bin"
[stages.a]
executable = "fake-a"
outputs = { x = "x.txt" }
args = ["--name", "a", "--out", "{out.x}"]
[stages.b]
executable = "fake-b"
inputs = { x = "x.txt" }
outputs = { y = "y.txt" }
args = ["--name", "b", "--in", "{in.x}", "--out", "{out.y}"]
)");
  ASSERT_EQ(scratch.prostasim("run", "FAKE_FAIL=b").code, 1);
  write_file(scratch / "segment/segmentation.json",
             R"({"organs": {"prostate": {"voxels": 21000, "volume_mm3": 21991.5, "dice": 0.947},
                            "bladder": {"voxels": 60000, "volume_mm3": 60318.6, "dice": 0.981}},
                 "dropped_components": 2})");
  write_file(scratch / "comparison/indentation/comparison.json",
             R"({"rmse_mm": 0.36, "markers": [{"marker": 1, "error_mm": 0.19}, {"marker": 2, "error_mm": 0.47}]})");
  std::string failed_log;
  for (const auto& entry : fs::directory_iterator(scratch / "logs"))
    if (entry.path().filename().string().rfind("b-", 0) == 0) failed_log = "logs/" + entry.path().filename().string();
  ASSERT_FALSE(failed_log.empty());

  const auto result = scratch.prostasim("report");
  ASSERT_EQ(result.code, 0) << result.output;
  const std::string html = read_file(scratch / "report.html");
  // Every JSON file of the case, rendered as tables at the end (stage graph or not).
  EXPECT_NE(html.find("<th>prostate</th><td>0.947</td><td>21991.5</td><td>21000</td>"), std::string::npos);
  EXPECT_NE(html.find("<th>rmse_mm</th><td>0.36</td>"), std::string::npos);
  // The summary says what failed, in words, with the failed run's log.
  EXPECT_NE(html.find("stage <a href=\"#stage-b\">b</a> failed on its last run (exit code 3, bad input: "
                      "fake_stage b: failing as asked)"), std::string::npos)
      << html.substr(0, 4000);
  EXPECT_NE(html.find("<a href=\"" + failed_log + "\">log</a>"), std::string::npos);
  EXPECT_NE(html.find("id=\"stage-a\""), std::string::npos);
  // three.js beside the page, byte for byte Debian's; no temporary folder left behind.
  EXPECT_EQ(read_file(scratch / "report_files/three.min.js"), read_file("/usr/share/javascript/three/three.min.js"));
  EXPECT_NE(read_file(scratch / "report_files/scene.js").find("window.PROSTASIM_SCENE = {"), std::string::npos);
  EXPECT_NE(html.find("<script src=\"report_files/three.min.js\"></script>"), std::string::npos);
  for (const auto& entry : fs::directory_iterator(scratch.dir()))
    EXPECT_EQ(entry.path().filename().string().find(".report_files."), std::string::npos) << entry.path();

  // Without three.js: exit 3 naming the file and the package; the old page stays whole.
  const auto missing = scratch.prostasim("report", "PROSTASIM_THREE_DIR=/no/three");
  EXPECT_EQ(missing.code, 3) << missing.output;
  EXPECT_NE(missing.output.find("/no/three/three.min.js: missing"), std::string::npos) << missing.output;
  EXPECT_NE(missing.output.find("libjs-three"), std::string::npos);
  EXPECT_EQ(read_file(scratch / "report.html"), html);
  EXPECT_TRUE(fs::exists(scratch / "report_files/scene.js"));
}

TEST(DriverReport, PlanningCardAndSectionSayWhichTargetsThePlansReachAndWhyNot) {
  ScratchCase scratch("report-plan");
  scratch.add_executable("prostasim-plan");
  scratch.write_pipeline(R"(use_defaults = false
bin_dir = "bin"
[stages.plan]
executable = "prostasim-plan"
outputs = { plan = "plan" }
args = ["--out-dir", "{out.plan}"]
)");
  // plan.json as prostasim-plan writes it (the keys the page reads), one target reached and one
  // unreachable at a tilt bound.
  write_file(scratch / "plan/plan.json", R"({"format": "prostasim-plan", "targets": 2, "reached": 1,
    "forward_runs": 23, "setup_s": 0.38, "planning_wall_s": 9.5, "planning": {"accept_mm": 0.5},
    "plans": [
      {"target": "apex", "status": "reached", "reached": true, "binding_constraints": [],
       "variables_at_bounds": [], "target_ras_mm": [3, 4, -14], "residual_error_mm": 0.0418,
       "predicted": {"tip_mm": [2.9986, 3.99996, -13.9589]}, "straight_line": {"error_mm": 0.0418},
       "variables": {"offset_along_mm": -8.26, "offset_lateral_mm": 2.99, "tilt_along_deg": 0,
                     "tilt_lateral_deg": 0, "depth_mm": 16.3, "bevel_deg": 0}, "iterations": 0},
      {"target": "lateral", "status": "unreachable", "reached": false,
       "binding_constraints": ["tilt_lateral_deg at its bound 30"], "variables_at_bounds": ["tilt_lateral_deg"],
       "target_ras_mm": [24, 5, -10], "residual_error_mm": 7.25, "predicted": {"tip_mm": [17.1, 5.2, -10.4]},
       "straight_line": {"error_mm": 9.75},
       "variables": {"offset_along_mm": -4, "offset_lateral_mm": 5, "tilt_along_deg": 1.5,
                     "tilt_lateral_deg": 30, "depth_mm": 22.4, "bevel_deg": 0}, "iterations": 8}]})");
  const auto result = scratch.prostasim("report");
  ASSERT_EQ(result.code, 0) << result.output;
  const std::string html = read_file(scratch / "report.html");
  auto number = [](const std::string& pointer, const std::string& text) {
    return "<span class=\"n\" data-source=\"plan/plan.json\" data-pointer=\"" + pointer + "\">" + text + "</span>";
  };
  // The summary card: how many are reached, each target's miss beside the straight line's.
  EXPECT_NE(html.find("<tr><th>targets reached</th><td>" + number("/reached", "1") + " of " + number("/targets", "2")),
            std::string::npos) << html.substr(0, 6000);
  EXPECT_NE(html.find(number("/plans/1/residual_error_mm", "7.250")), std::string::npos);
  EXPECT_NE(html.find(number("/plans/1/straight_line/error_mm", "9.750")), std::string::npos);
  // The stage section: one row per target with the plan's variables and why it is unreachable.
  const auto section = html.find("id=\"stage-plan\"");
  ASSERT_NE(section, std::string::npos);
  const std::string rest = html.substr(section);
  EXPECT_NE(rest.find(number("/plans/1/variables/tilt_lateral_deg", "30.00")), std::string::npos) << rest;
  EXPECT_NE(rest.find("<span class=\"stale\">" + std::string("<span data-source=\"plan/plan.json\" data-pointer=\"/plans/1/status\">unreachable</span>")),
            std::string::npos) << rest;
  EXPECT_NE(rest.find("tilt_lateral_deg at its bound 30"), std::string::npos);
  EXPECT_NE(rest.find(number("/plans/0/predicted/tip_mm/2", "-13.96")), std::string::npos);
}

}  // namespace
