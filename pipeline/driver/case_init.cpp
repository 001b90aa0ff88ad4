#include "case_init.hpp"

#include <cstring>
#include <iostream>

#include <fmt/format.h>

#include "pipeline_spec.hpp"
#include "prostasim/pipeline/atomic_file.hpp"

namespace prostasim::driver {
namespace fs = std::filesystem;

namespace {
// The label map keeps its extension (.nii, .nii.gz, .nrrd or .seg.nrrd), so the reader sees what it is.
std::string label_map_extension(const fs::path& path) {
  const std::string name = path.filename().string();
  for (const char* ext : {".nii.gz", ".nii", ".seg.nrrd", ".nrrd"})
    if (name.size() > std::strlen(ext) && name.compare(name.size() - std::strlen(ext), std::string::npos, ext) == 0)
      return ext;
  throw PipelineError(fmt::format("{}: a label map must be NIfTI (.nii, .nii.gz), NRRD (.nrrd, one file) or a "
                                  "3D Slicer segmentation (.seg.nrrd)", path.string()));
}

void copy_input(const fs::path& from, const fs::path& to) {
  if (!fs::is_regular_file(from))
    throw PipelineError(fmt::format("{}: no such file", from.string()));
  fs::create_directories(to.parent_path());
  // Copied, not linked: the case must keep what it was built from even if the original moves.
  pipeline::AtomicFile target(to);
  fs::copy_file(from, target.temp_path(), fs::copy_options::overwrite_existing);
  target.commit();
}

const char* kHeader =
    "# ProstaSim case, made by `prostasim init`.\n"
    "# Settings here override data/pipeline/default.toml key by key (see docs/driver.md):\n"
    "#   [stages.mesh.parameters]\n"
    "#   facet_size_mm = 4.0\n"
    "# Then `prostasim status` says what is stale and why, and `prostasim run` reruns it.\n\n";
}  // namespace

void init_case(const InitOptions& options) {
  if (options.phantom == !options.labels.empty())
    throw PipelineError("init: give either --phantom or --labels FILE (with --label-table TABLE)");
  if (!options.labels.empty() && options.label_table.empty())
    throw PipelineError("init: --labels needs --label-table TABLE (CSV label,organ, or segment,organ for a 3D Slicer "
                        "segmentation; see data/label_tables/)");
  const fs::path case_dir = fs::absolute(options.case_dir).lexically_normal();
  const fs::path pipeline_file = case_dir / "pipeline.toml";
  if (fs::exists(pipeline_file) && !options.force)
    throw PipelineError(fmt::format("{} already exists; use --force to overwrite it",
                                    pipeline_file.string()));
  fs::create_directories(case_dir);

  std::string text = kHeader;
  if (options.phantom) {
    text += "# Built from the bundled synthetic phantom (stage phantom).\n";
    if (options.seed >= 0)
      text += fmt::format("[stages.phantom.parameters]\nseed = {}\n", options.seed);
  } else {
    const fs::path labels = fs::path("input") / ("labels" + label_map_extension(options.labels));
    const fs::path table = fs::path("input") / "label_table.csv";
    copy_input(options.labels, case_dir / labels);
    copy_input(options.label_table, case_dir / table);
    text += fmt::format("# Built from a user's segmentation: {}\n# with label table {}\n\n",
                        fs::absolute(options.labels).string(),
                        fs::absolute(options.label_table).string());
    text += "[stages.phantom]\nenabled = false\n\n";
    text += fmt::format("[stages.segment.inputs]\nlabels = \"{}\"\nlabel_table = \"{}\"\n\n",
                        labels.string(), table.string());
    // A user's case has no phantom.json: the scenarios find the guide's place from the mesh.
    if (!options.markers.empty()) {
      copy_input(options.markers, case_dir / "input" / "markers.csv");
      text += "[stages.simulate_indentation.inputs]\nmarkers = \"input/markers.csv\"\nphantom = false\n\n";
      text += "[stages.twin.inputs]\nmarkers = \"input/markers.csv\"\nphantom = false\n\n";
      text += "[stages.diagnose.inputs]\nmarkers = \"input/markers.csv\"\nphantom = false\n\n";
      text += "[stages.diagnose_insertion.inputs]\nmarkers = \"input/markers.csv\"\nphantom = false\n";
    } else {
      text +=
          "# No markers and no measurements: simulate without markers; the synthetic-twin,\n"
          "# comparison and diagnosis stages need them, so they are off.\n"
          "[stages.simulate_indentation.inputs]\nmarkers = false\nphantom = false\n\n"
          "[stages.twin]\nenabled = false\n\n[stages.compare_indentation]\nenabled = false\n\n"
          "[stages.compare_insertion]\nenabled = false\n\n[stages.diagnose]\nenabled = false\n\n"
          "[stages.diagnose_insertion]\nenabled = false\n\n"
          "# The report shows what there is: no measurements, comparisons or diagnoses to read.\n"
          "[stages.report.inputs]\ntruth = false\nmeasured_markers = false\nmeasured_force = false\n"
          "measured_tip = false\nmeasured_needle_force = false\ncomparison_indentation = false\n"
          "comparison_insertion = false\ndiagnosis = false\ndiagnosis_insertion = false\n";
    }
  }
  if (!options.targets.empty()) {
    const std::string name = options.targets.size() > 5 && options.targets.compare(options.targets.size() - 5, 5, ".json") == 0
                                 ? "targets.mrk.json"
                                 : "targets.csv";
    copy_input(options.targets, case_dir / "input" / name);
    text += fmt::format("\n# Needle targets given: plan the insertions that reach them.\n[stages.plan]\nenabled = true\n\n"
                        "[stages.plan.inputs]\ntargets = \"input/{}\"\n",
                        name);
  }
  pipeline::write_text_atomic(pipeline_file, text);
  std::cout << "prostasim: made case " << case_dir.string() << " (" << pipeline_file.filename().string()
            << "); next: prostasim run -C " << case_dir.string() << "\n";
}

}  // namespace prostasim::driver
