// prostasim-phantom: a synthetic male pelvis (labels, MR-like image, markers) for the pipeline.
//   prostasim-phantom --out-dir case/phantom [--seed 7] [--parameters my_phantom.json]
//                     [--spacing 1.0] [--noise-sigma 30] [--scale 1.05] [--tilt-deg 8]
// Writes labels.nii.gz, mr.nii.gz, organs.csv, markers.csv (marker,x_mm,y_mm,z_mm) and
// phantom.json (parameters and the derived geometry later stages use as defaults).
#include <filesystem>
#include <iostream>
#include <optional>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "prostasim/segmentation/nifti_io.hpp"
#include "prostasim/segmentation/organ_table.hpp"
#include "prostasim/segmentation/phantom.hpp"

#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;

int main(int argc, char** argv) {
  return pipeline::run_stage("phantom", [&] {
    // 1. Options: defaults from data/phantom/default.json, then the command line.
    CLI::App app{"Generate the synthetic pelvis phantom: labels, MR-like image, markers"};
    std::string out_dir, parameters_path = (fs::path(pipeline::data_dir()) / "phantom/default.json").string();
    std::string organs_path = (fs::path(pipeline::data_dir()) / "organs.csv").string();
    std::optional<std::uint64_t> seed;
    std::optional<double> spacing, noise_sigma, scale, tilt, bias;
    std::vector<double> prostate_size;
    app.add_option("--out-dir", out_dir, "folder for the phantom's files")->required();
    app.add_option("--parameters", parameters_path, "phantom parameters (JSON)");
    app.add_option("--organs", organs_path, "canonical organ table (id,organ,kind)");
    app.add_option("--seed", seed, "random seed (shape variety, bias field, noise)");
    app.add_option("--spacing", spacing, "isotropic voxel size in mm")->check(CLI::Range(0.25, 4.0));
    app.add_option("--noise-sigma", noise_sigma, "Rician noise sigma (intensity units)")
        ->check(CLI::Range(0.0, 500.0));
    app.add_option("--bias", bias, "bias field amplitude (fraction)")->check(CLI::Range(0.0, 0.5));
    app.add_option("--scale", scale, "anatomy scale factor")->check(CLI::Range(0.7, 1.3));
    app.add_option("--tilt-deg", tilt, "pelvic tilt about the x axis, degrees")
        ->check(CLI::Range(-25.0, 25.0));
    app.add_option("--prostate-size", prostate_size, "prostate widths x,y,z in mm")
        ->expected(3)->delimiter(',');
    stages::parse_stage_options(app, argc, argv);
    segmentation::PhantomParameters parameters =
        fs::exists(parameters_path)
            ? segmentation::PhantomParameters::from_json(pipeline::read_json_file(parameters_path), parameters_path)
            : segmentation::PhantomParameters{};
    if (seed) parameters.seed = *seed;
    if (spacing) parameters.spacing_mm = *spacing;
    if (noise_sigma) parameters.noise_sigma = *noise_sigma;
    if (bias) parameters.bias_field_amplitude = *bias;
    if (scale) parameters.scale = *scale;
    if (tilt) parameters.pelvic_tilt_deg = *tilt;
    if (!prostate_size.empty())
      parameters.prostate_size_mm = {prostate_size[0], prostate_size[1], prostate_size[2]};
    nlohmann::json options = parameters.to_json();
    options["out_dir"] = out_dir;
    options["parameters_file"] = fs::exists(parameters_path) ? parameters_path : "(built-in defaults)";
    options["organs"] = organs_path;
    pipeline::print_effective_options("phantom", options);

    // 2. Build the anatomy, the image and the markers in memory (nothing is written on failure).
    pipeline::print_step("phantom", 2, "Generate labels, MR-like image and markers");
    pipeline::Stopwatch clock;
    const segmentation::OrganTable organs = segmentation::OrganTable::read_csv(organs_path);
    segmentation::OrganIds ids;
    for (const segmentation::Organ& organ : organs.organs()) ids[organ.name] = organ.id;
    const segmentation::Phantom phantom = segmentation::generate_phantom(parameters, ids);
    const auto& dims = phantom.labels.geometry.dims;
    std::cout << fmt::format("  grid {} x {} x {} voxels of {} mm, {} thin-gap voxels closed, {:.2f} s\n",
                             dims[0], dims[1], dims[2], parameters.spacing_mm,
                             phantom.thin_gap_voxels_closed, clock.seconds());

    // 3. Write the outputs, each atomically.
    pipeline::print_step("phantom", 3, "Write labels.nii.gz, mr.nii.gz, organs.csv, markers.csv, phantom.json");
    const fs::path out(out_dir);
    segmentation::write_label_image(out / "labels.nii.gz", phantom.labels);
    segmentation::write_intensity_image(out / "mr.nii.gz", phantom.mr);
    organs.write_csv(out / "organs.csv");
    pipeline::CsvTable markers({"marker", "x_mm", "y_mm", "z_mm"});
    for (const segmentation::PhantomMarker& m : phantom.markers)
      markers.add_row({std::to_string(m.id), pipeline::format_number(m.position_mm.x()),
                       pipeline::format_number(m.position_mm.y()), pipeline::format_number(m.position_mm.z())});
    markers.write(out / "markers.csv");
    nlohmann::json description = phantom.description();
    description["organs_csv"] = "organs.csv";
    pipeline::write_json_atomic(out / "phantom.json", description);
    std::cout << fmt::format("  wrote {} in {:.2f} s, peak memory {:.0f} MiB\n", out.string(),
                             clock.seconds(), pipeline::peak_memory_mib());
  });
}
