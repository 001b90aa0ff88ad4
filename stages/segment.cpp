// prostasim-segment: a clean canonical label map from a user's label map or from an MR image.
//   prostasim-segment --labels seg.nii.gz --label-table my_labels.csv --out-dir case/segment
//   prostasim-segment --mr case/phantom/mr.nii.gz --phantom-json case/phantom/phantom.json
//                     --truth case/phantom/labels.nii.gz --out-dir case/segment_mr
// Writes labels_clean.nii.gz (canonical ids, same world frame), organs.csv (organs present) and
// segmentation.json (per organ: voxels, volume, components, bounding box, Dice with --truth).
#include <filesystem>
#include <iostream>
#include <optional>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "prostasim/segmentation/intensity_segmentation.hpp"
#include "prostasim/segmentation/label_cleaning.hpp"
#include "prostasim/segmentation/label_map_reader.hpp"
#include "prostasim/segmentation/nifti_io.hpp"
#include "prostasim/segmentation/organ_table.hpp"
#include "prostasim/segmentation/segmentation_report.hpp"
#include "prostasim/segmentation/spacing_choice.hpp"

#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;

int main(int argc, char** argv) {
  return pipeline::run_stage("segment", [&] {
    // 1. Options.
    CLI::App app{"Clean a label map or segment an MR image into canonical organs"};
    std::string labels_path, mr_path, label_table_path, phantom_json_path, truth_path, out_dir;
    std::string organs_path = (fs::path(pipeline::data_dir()) / "organs.csv").string();
    std::string spacing_option = "auto";
    bool ignore_unmapped = false;
    segmentation::CleaningOptions cleaning;
    auto* labels_opt = app.add_option("--labels", labels_path, "input label map (NIfTI, NRRD or 3D Slicer .seg.nrrd)");
    auto* mr_opt = app.add_option("--mr", mr_path, "input MR-like image (NIfTI), segmented automatically");
    labels_opt->excludes(mr_opt);
    app.add_option("--label-table", label_table_path,
                   "label,organ or segment,organ CSV for --labels (default: canonical ids; Slicer segment names)");
    app.add_option("--organs", organs_path, "canonical organ table (id,organ,kind)");
    app.add_option("--phantom-json", phantom_json_path,
                   "seeds and intensities for --mr (default: phantom.json beside the image)");
    app.add_option("--truth", truth_path, "truth label map (canonical ids) for Dice per organ");
    app.add_option("--out-dir", out_dir, "folder for labels_clean.nii.gz, organs.csv, segmentation.json")
        ->required();
    app.add_option("--spacing", spacing_option, "resample to this isotropic spacing: auto, 0 (never) or mm");
    app.add_option("--margin-mm", cleaning.margin_mm,
                   "surrounding tissue margin around a partial segmentation")->check(CLI::Range(0.0, 200.0));
    app.add_option("--closing-radius", cleaning.closing_radius_voxels,
                   "morphological closing radius per organ, voxels (0 = off)")->check(CLI::Range(0, 5));
    app.add_option("--smooth", cleaning.smoothing_iterations, "majority-filter passes (0 = off)")
        ->check(CLI::Range(0, 10));
    app.add_option("--close-gaps", cleaning.close_gap_voxels,
                   "close surrounding-tissue layers this thin between organs, voxels (0 = off)")
        ->check(CLI::Range(0, 3));
    app.add_flag("--ignore-unmapped", ignore_unmapped, "treat label values missing from the table as outside");
    stages::parse_stage_options(app, argc, argv);
    PROSTASIM_CHECK(!labels_path.empty() || !mr_path.empty(), pipeline::UsageError,
                    "give either --labels (a label map) or --mr (an image to segment)");
    const bool from_mr = !mr_path.empty();
    if (from_mr && phantom_json_path.empty()) phantom_json_path = (fs::path(mr_path).parent_path() / "phantom.json").string();
    pipeline::print_effective_options(
        "segment", {{"input", from_mr ? "mr" : "labels"}, {"labels", labels_path}, {"mr", mr_path},
                    {"label_table", label_table_path.empty() ? "(canonical ids)" : label_table_path},
                    {"organs", organs_path}, {"phantom_json", from_mr ? phantom_json_path : ""},
                    {"truth", truth_path}, {"out_dir", out_dir}, {"spacing", spacing_option},
                    {"margin_mm", cleaning.margin_mm}, {"closing_radius_voxels", cleaning.closing_radius_voxels},
                    {"smoothing_iterations", cleaning.smoothing_iterations},
                    {"close_gap_voxels", cleaning.close_gap_voxels}, {"ignore_unmapped", ignore_unmapped}});
    pipeline::Stopwatch clock;
    const segmentation::OrganTable organs = segmentation::OrganTable::read_csv(organs_path);
    nlohmann::json report = {{"stage", "segment"}, {"input", from_mr ? mr_path : labels_path}};

    // 2. Read the input and bring it to canonical organ ids.
    pipeline::print_step("segment", 2, from_mr ? "Segment the MR image (median, bias field, intensity classes, seeds)"
                                     : "Read the label map and map its labels to organs");
    segmentation::LabelImage canonical =
        from_mr ? segmentation::segment_mr_image(mr_path, phantom_json_path, organs, report)
                : segmentation::read_canonical_labels(labels_path, label_table_path, organs, organs_path, ignore_unmapped, report);
    if (from_mr)
      std::cout << fmt::format("  bias field {:.3f}..{:.3f}, {:.2f} s\n",
                               report["intensity_segmentation"]["bias_field_min"].get<double>(),
                               report["intensity_segmentation"]["bias_field_max"].get<double>(), clock.seconds());

    // 3. Resample (nearest label) when asked or when the voxels are very anisotropic.
    const segmentation::SpacingChoice spacing = segmentation::choose_isotropic_spacing(spacing_option, canonical.geometry);
    pipeline::print_step("segment", 3, spacing.spacing_mm > 0
                                 ? fmt::format("Resample to {} mm isotropic ({})", spacing.spacing_mm, spacing.reason)
                                 : fmt::format("Keep the input grid ({})", spacing.reason));
    report["resampling"] = {{"input_spacing_mm", canonical.geometry.spacing_mm},
                            {"resampled", spacing.spacing_mm > 0}, {"reason", spacing.reason}};
    if (spacing.spacing_mm > 0) canonical = segmentation::resample_isotropic(canonical, spacing.spacing_mm);
    report["resampling"]["output_spacing_mm"] = canonical.geometry.spacing_mm;

    // 4. Clean: partial-segmentation completion, components, holes, voids, thin gaps.
    pipeline::print_step("segment", 4, "Clean: largest component per organ, the body only, holes, voids, thin gaps");
    segmentation::CleaningReport cleaning_report;
    const segmentation::LabelImage clean = segmentation::clean_label_map(canonical, organs, cleaning, cleaning_report);
    std::cerr << segmentation::detached_pieces_warning(cleaning_report);
    std::cout << fmt::format("  {} voxels, {:.2f} s\n", fmt::join(clean.geometry.dims, " x "), clock.seconds());

    // 5. Report per organ (Dice against the truth when given) and write the outputs.
    pipeline::print_step("segment", 5, "Report and write labels_clean.nii.gz, organs.csv, segmentation.json");
    std::optional<segmentation::LabelImage> truth;
    if (!truth_path.empty()) truth = segmentation::sample_labels_onto(segmentation::read_label_image(truth_path), clean.geometry, 0);
    report.update(segmentation::clean_label_report(clean, organs, cleaning_report, truth ? &*truth : nullptr));
    if (truth) report["truth"] = truth_path;
    const fs::path out(out_dir);
    segmentation::write_label_image(out / "labels_clean.nii.gz", clean);
    segmentation::organs_present(clean, organs).write_csv(out / "organs.csv");
    report["seconds"] = clock.seconds();
    pipeline::write_json_atomic(out / "segmentation.json", report);
    std::cout << segmentation::organ_summary_text(report) << fmt::format("  wrote {} in {:.2f} s, peak memory {:.0f} MiB\n",
                                                           out.string(), clock.seconds(), pipeline::peak_memory_mib());
  });
}
