// prostasim-segment: a clean canonical label map from a user's label map or from an MR image.
//   prostasim-segment --labels seg.nii.gz --label-table my_labels.csv --out-dir case/segment
//   prostasim-segment --mr case/phantom/mr.nii.gz --phantom-json case/phantom/phantom.json
//                     --truth case/phantom/labels.nii.gz --out-dir case/segment_mr
// Writes labels_clean.nii.gz (canonical ids, same world frame), organs.csv (organs present) and
// segmentation.json (per organ: voxels, volume, components, bounding box, Dice with --truth).
#include <filesystem>
#include <iostream>
#include <optional>
#include <set>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "prostasim/segmentation/intensity_segmentation.hpp"
#include "prostasim/segmentation/label_cleaning.hpp"
#include "prostasim/segmentation/label_map_reader.hpp"
#include "prostasim/segmentation/nifti_io.hpp"
#include "prostasim/segmentation/organ_table.hpp"

#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;

namespace {
// "auto": resample only when the voxels are markedly anisotropic (max/min spacing > 1.5), to
// max(smallest spacing, 1 mm); a number resamples to that spacing; 0 never resamples.
double chosen_spacing(const std::string& option, const ImageGeometry& g, std::string& why) {
  const double smallest = *std::min_element(g.spacing_mm.begin(), g.spacing_mm.end());
  const double largest = *std::max_element(g.spacing_mm.begin(), g.spacing_mm.end());
  if (option == "auto") {
    if (largest / smallest > 1.5) {
      why = fmt::format("auto: anisotropy {:.2f} > 1.5, resampled to max(smallest spacing, 1 mm)",
                        largest / smallest);
      return std::max(smallest, 1.0);
    }
    why = "auto: voxels near isotropic, kept";
    return 0.0;
  }
  double value = 0;
  try {
    std::size_t used = 0;
    value = std::stod(option, &used);
    if (used != option.size()) throw std::invalid_argument(option);
  } catch (const std::exception&) {
    throw UsageError(fmt::format("--spacing {}: expected auto, 0 or a spacing in mm", option));
  }
  PROSTASIM_CHECK(value >= 0 && value <= 10, UsageError,
                  fmt::format("--spacing {} mm is outside [0, 10]", value));
  why = value > 0 ? "requested" : "requested: no resampling";
  return value;
}
}  // namespace

int main(int argc, char** argv) {
  return run_stage("segment", [&] {
    // 1. Options.
    CLI::App app{"Clean a label map or segment an MR image into canonical organs"};
    std::string labels_path, mr_path, label_table_path, phantom_json_path, truth_path, out_dir;
    std::string organs_path = (fs::path(data_dir()) / "organs.csv").string();
    std::string spacing_option = "auto";
    bool ignore_unmapped = false;
    CleaningOptions cleaning;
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
    parse_stage_options(app, argc, argv);
    PROSTASIM_CHECK(!labels_path.empty() || !mr_path.empty(), UsageError,
                    "give either --labels (a label map) or --mr (an image to segment)");
    const bool from_mr = !mr_path.empty();
    if (from_mr && phantom_json_path.empty()) phantom_json_path = (fs::path(mr_path).parent_path() / "phantom.json").string();
    print_effective_options("segment", {{"input", from_mr ? "mr" : "labels"},
                                        {"labels", labels_path},
                                        {"mr", mr_path},
                                        {"label_table", label_table_path.empty() ? "(canonical ids)" : label_table_path},
                                        {"organs", organs_path},
                                        {"phantom_json", from_mr ? phantom_json_path : ""},
                                        {"truth", truth_path},
                                        {"out_dir", out_dir},
                                        {"spacing", spacing_option},
                                        {"margin_mm", cleaning.margin_mm},
                                        {"closing_radius_voxels", cleaning.closing_radius_voxels},
                                        {"smoothing_iterations", cleaning.smoothing_iterations},
                                        {"close_gap_voxels", cleaning.close_gap_voxels},
                                        {"ignore_unmapped", ignore_unmapped}});
    Stopwatch clock;
    const OrganTable organs = OrganTable::read_csv(organs_path);
    nlohmann::json report = {{"stage", "segment"}, {"input", from_mr ? mr_path : labels_path}};

    // 2. Read the input and bring it to canonical organ ids.
    LabelImage canonical;
    if (!from_mr) {
      print_step("segment", 2, "Read the label map and map its labels to organs");
      const LabelImage raw = read_label_volume(labels_path);
      const LabelMapping mapping = label_mapping_for(labels_path, label_table_path, organs, ignore_unmapped);
      MappingReport mapping_report;
      canonical = map_to_canonical(raw, mapping, organs, ignore_unmapped, labels_path,
                                   label_table_path.empty() ? organs_path : label_table_path,
                                   mapping_report);
      report["mapping"] = to_json(mapping_report);
      report["source"] = describe_label_source(labels_path);
    } else {
      print_step("segment", 2, "Segment the MR image (median, bias field, intensity classes, seeds)");
      const IntensityImage mr = read_intensity_image(mr_path);
      PROSTASIM_CHECK(fs::exists(phantom_json_path), InputError,
                      fmt::format("{}: not found; the intensity path needs seeds and intensities "
                                  "(--phantom-json)",
                                  phantom_json_path));
      const IntensityAtlas atlas =
          IntensityAtlas::from_phantom_json(read_json_file(phantom_json_path), phantom_json_path);
      IntensitySegmentationReport intensity_report;
      canonical = segment_intensity_image(mr, organs, atlas, IntensitySegmentationOptions{}, intensity_report);
      report["intensity_segmentation"] = intensity_report.to_json();
      std::cout << fmt::format("  bias field {:.3f}..{:.3f}, {:.2f} s\n", intensity_report.bias_field_min,
                               intensity_report.bias_field_max, clock.seconds());
    }

    // 3. Resample (nearest label) when asked or when the voxels are very anisotropic.
    std::string why;
    const double spacing = chosen_spacing(spacing_option, canonical.geometry, why);
    const auto input_spacing = canonical.geometry.spacing_mm;
    if (spacing > 0) {
      print_step("segment", 3, fmt::format("Resample to {} mm isotropic ({})", spacing, why));
      canonical = resample_isotropic(canonical, spacing);
    } else {
      print_step("segment", 3, fmt::format("Keep the input grid ({})", why));
    }
    report["resampling"] = {{"input_spacing_mm", input_spacing},
                            {"output_spacing_mm", canonical.geometry.spacing_mm},
                            {"resampled", spacing > 0},
                            {"reason", why}};

    // 4. Clean: partial-segmentation completion, components, holes, voids, thin gaps.
    print_step("segment", 4, "Clean: largest component per organ, holes, voids, thin gaps");
    CleaningReport cleaning_report;
    const LabelImage clean = clean_label_map(canonical, organs, cleaning, cleaning_report);
    const auto& d = clean.geometry.dims;
    std::cout << fmt::format("  {} x {} x {} voxels, {:.2f} s\n", d[0], d[1], d[2], clock.seconds());

    // 5. Report per organ (Dice against the truth when given) and write the outputs.
    print_step("segment", 5, "Report and write labels_clean.nii.gz, organs.csv, segmentation.json");
    std::optional<LabelImage> truth;
    if (!truth_path.empty()) truth = sample_labels_onto(read_label_image(truth_path), clean.geometry, 0);
    nlohmann::json organ_summary = summarize_organs(clean, organs, truth ? &*truth : nullptr);
    const nlohmann::json cleaning_json = to_json(cleaning_report);
    for (auto& [name, entry] : organ_summary.items())
      if (cleaning_json["organs"].contains(name)) entry.update(cleaning_json["organs"][name]);
    report["organs"] = organ_summary;
    report["absent_organs"] = cleaning_report.absent_organs;
    report["cleaning"] = cleaning_json;
    report["cleaning"].erase("organs");
    report["voxel_to_world"] = {clean.geometry.voxel_to_world.row(0), clean.geometry.voxel_to_world.row(1),
                                clean.geometry.voxel_to_world.row(2)};
    report["dims"] = clean.geometry.dims;
    if (truth) report["truth"] = truth_path;

    OrganTable present;
    std::set<int> ids(clean.voxels.begin(), clean.voxels.end());
    for (const Organ& organ : organs.organs())
      if (ids.count(organ.id)) present.add(organ);
    const fs::path out(out_dir);
    write_label_image(out / "labels_clean.nii.gz", clean);
    present.write_csv(out / "organs.csv");
    report["seconds"] = clock.seconds();
    write_json_atomic(out / "segmentation.json", report);

    for (const auto& [name, entry] : organ_summary.items())
      std::cout << fmt::format("  {:<12} {:>9} voxels {:>10.0f} mm3  components {}/{} dropped{}\n", name,
                               entry["voxel_count"].get<std::int64_t>(), entry["volume_mm3"].get<double>(),
                               entry.value("components_dropped", 0), entry.value("components_found", 1),
                               entry.contains("dice") ? fmt::format("  Dice {:.4f}", entry["dice"].get<double>()) : "");
    if (!cleaning_report.absent_organs.empty()) {
      std::string absent;
      for (const auto& name : cleaning_report.absent_organs) absent += (absent.empty() ? "" : ", ") + name;
      std::cout << "  absent organs: " << absent << "\n";
    }
    std::cout << fmt::format("  wrote {} in {:.2f} s, peak memory {:.0f} MiB\n", out.string(), clock.seconds(),
                             peak_memory_mib());
  });
}
