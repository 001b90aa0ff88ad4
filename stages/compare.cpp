// prostasim-compare: simulated against measured marker displacements or needle-tip positions.
//   prostasim-compare --simulated results/indentation/markers.csv
//                     --measured measured/markers.csv --out-dir comparison/indentation
//   prostasim-compare --kind tip --simulated results/insertion/tip.csv
//                     --measured measured/tip.csv --out-dir comparison/insertion
// Writes comparison.json, comparison.txt (a readable table) and PNG figures (matplotlib).
#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>

#include "prostasim/diagnosis/comparison.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/stage.hpp"

#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;
using namespace prostasim::diagnosis;

int main(int argc, char** argv) {
  return pipeline::run_stage("compare", [&] {
    // 1. Options.
    CLI::App app{"Compare simulated with measured markers or needle-tip positions"};
    std::string kind = "markers", simulated_path, measured_path, out_dir;
    bool figures = true;
    app.add_option("--kind", kind, "markers or tip")->check(CLI::IsMember({"markers", "tip"}));
    app.add_option("--simulated", simulated_path, "simulated markers.csv or tip.csv")->required();
    app.add_option("--measured", measured_path, "measured data in the same CSV form")->required();
    app.add_option("--out-dir", out_dir, "folder for comparison.json, comparison.txt, figures")
        ->required();
    app.add_flag("!--no-figures", figures, "skip the matplotlib figures");
    stages::parse_stage_options(app, argc, argv);
    pipeline::print_effective_options("compare", {{"kind", kind},
                                        {"simulated", simulated_path},
                                        {"measured", measured_path},
                                        {"out_dir", out_dir},
                                        {"figures", figures}});

    // 2. Read both data sets and compare.
    pipeline::print_step("compare", 2, "Read and compare " + kind);
    nlohmann::json report;
    std::string table;
    if (kind == "markers") {
      const auto comparison = compare_markers(MarkerTracks::read_csv(simulated_path),
                                              MarkerTracks::read_csv(measured_path),
                                              simulated_path, measured_path);
      report = to_json(comparison);
      table = format_table(comparison);
    } else {
      const auto comparison =
          compare_tips(TipTrajectory::read_csv(simulated_path), TipTrajectory::read_csv(measured_path));
      report = to_json(comparison);
      table = format_table(comparison);
    }
    report["simulated"] = simulated_path;
    report["measured"] = measured_path;
    std::cout << table;

    // 3. Write the report, the table and the figures.
    pipeline::print_step("compare", 3, "Write comparison.json, comparison.txt and figures");
    const fs::path out(out_dir);
    if (figures) {
      nlohmann::json figure_list = nlohmann::json::array();
      const fs::path staged = out / ".comparison_for_plot.json";
      pipeline::write_json_atomic(staged, report);
      pipeline::run_python_script("plots/plot_comparison.py", {staged.string(), out.string()});
      fs::remove(staged);
      for (const char* name : kind == "markers"
                                  ? std::vector<const char*>{"marker_arrows.png", "marker_errors.png"}
                                  : std::vector<const char*>{"tip_trajectory.png", "tip_errors.png"})
        figure_list.push_back(name);
      report["figures"] = figure_list;
    }
    pipeline::write_text_atomic(out / "comparison.txt", table);
    pipeline::write_json_atomic(out / "comparison.json", report);
    std::cout << "wrote " << (out / "comparison.json").string() << "\n";
  });
}
