// prostasim-surface: one closed triangulated surface per organ, conforming at interfaces.
//   prostasim-surface --labels labels_clean.nii.gz --organs organs.csv --out-dir surfaces/
// Writes <out-dir>/<organ>.stl and .ply for every organ whose surface passes its checks,
// surfaces.vtp (cell data "organ") and surfaces.json (checks, reasons, edges per organ); exit 3
// after writing when an organ failed, naming each with its reasons. Coordinates: world mm, RAS,
// tagged SPACE=RAS in every file so 3D Slicer overlays them on the label map.
#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include "prostasim/meshing/mesh_quality.hpp"
#include "prostasim/meshing/organ_surfaces.hpp"
#include "prostasim/meshing/surface_report.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/heartbeat.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "prostasim/segmentation/nifti_io.hpp"
#include "prostasim/segmentation/organ_table.hpp"

#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;

int main(int argc, char** argv) {
  return pipeline::run_stage("surface", [&] {
    // 1. Options.
    CLI::App app{"Per-organ closed surfaces of a cleaned label map"};
    std::string labels_path, organs_path, out_dir;
    meshing::SurfaceSettings settings;
    double volume_tolerance = 0.05;
    app.add_option("--labels", labels_path, "cleaned label map (canonical organ ids)")->required();
    app.add_option("--organs", organs_path, "organ table (id,organ,kind)")->required();
    app.add_option("--out-dir", out_dir, "folder for the surface files")->required();
    app.add_option("--edge-mm", settings.target_mean_edge_mm, "target mean triangle edge length");
    app.add_option("--edge-tolerance", settings.edge_tolerance, "relative tolerance on each organ's mean edge");
    app.add_option("--facet-distance-mm", settings.facet_distance_mm, "max distance to boundary");
    app.add_option("--facet-angle-deg", settings.facet_angle_deg, "min triangle angle (<= 30)");
    app.add_option("--volume-tolerance", volume_tolerance,
                   "allowed relative difference of enclosed and voxel volume (organs > 10 cm^3)");
    app.add_option("--seed", settings.seed, "random seed");
    stages::parse_stage_options(app, argc, argv);
    pipeline::print_effective_options("surface", {{"labels", labels_path},
                                        {"organs", organs_path},
                                        {"out_dir", out_dir},
                                        {"edge_mm", settings.target_mean_edge_mm},
                                        {"edge_tolerance", settings.edge_tolerance},
                                        {"facet_distance_mm", settings.facet_distance_mm},
                                        {"facet_angle_deg", settings.facet_angle_deg},
                                        {"volume_tolerance", volume_tolerance},
                                        {"seed", settings.seed}});

    // 2. Read inputs.
    pipeline::print_step("surface", 2, "Read the label map and the organ table");
    const segmentation::LabelImage labels = segmentation::read_label_image(labels_path);
    const segmentation::OrganTable organs = segmentation::OrganTable::read_csv(organs_path);

    // 3. Mesh the boundary complex to the target edge length, each organ sized on its own.
    pipeline::print_step("surface", 3, fmt::format("Triangulate organ boundaries (mean edge {} mm per organ)",
                                         settings.target_mean_edge_mm));
    settings.progress = pipeline::print_progress_line;
    settings.volume_tolerance = volume_tolerance;
    const meshing::SurfaceMeshResult result = meshing::mesh_organ_surfaces(labels, organs, settings, labels_path);

    // 4. Check every surface (CGAL Polygon_mesh_processing); an organ that fails is reported with
    //    its reasons and not written, the others are.
    pipeline::print_step("surface", 4, "Check closed, crossing triangles, orientation, volume per organ");
    const meshing::MeshQuality quality = meshing::compute_mesh_quality(result.complex.mesh, result.complex.facets,
                                                     result.complex.organ_voxel_volume_mm3);
    const auto verdicts = meshing::judge_organ_surfaces(result, quality, volume_tolerance);
    std::cout << meshing::organ_surface_table(verdicts);
    std::vector<meshing::OrganSurface> written;
    std::vector<std::string> failures;
    nlohmann::json organ_reports = nlohmann::json::array();
    for (const auto& v : verdicts) {
      organ_reports.push_back(to_json(v));
      if (v.ok()) written.push_back(*v.surface);
      else failures.push_back(v.surface->organ + " " + v.reason_text());
    }

    // 5. Write the files of every organ that passed, and the report of all.
    pipeline::print_step("surface", 5, fmt::format("Write STL, PLY, surfaces.vtp and surfaces.json ({} of {} organs)",
                                         written.size(), verdicts.size()));
    const fs::path out(out_dir);
    for (const auto& surface : written) {
      meshing::write_surface_stl(out / (surface.organ + ".stl"), surface);
      meshing::write_surface_ply(out / (surface.organ + ".ply"), surface);
    }
    if (!written.empty()) meshing::write_surfaces_vtp(out / "surfaces.vtp", written);
    pipeline::write_json_atomic(out / "surfaces.json",
                      {{"input", labels_path},
                       {"coordinates", "world millimetres, RAS; STL header and PLY comment say SPACE=RAS, "
                                       "surfaces.vtp has field data SPACE=RAS (3D Slicer reads these tags)"},
                       {"target_mean_edge_mm", settings.target_mean_edge_mm},
                       {"edge_tolerance_relative", settings.edge_tolerance},
                       {"facet_distance_mm", settings.facet_distance_mm},
                       {"facet_angle_deg", settings.facet_angle_deg},
                       {"seed", settings.seed},
                       {"mean_edge_mm", quality.surface_edges_mm.mean},
                       {"edge_stddev_mm", quality.surface_edges_mm.stddev},
                       {"conforming", "interfaces are shared triangles of one multi-material complex"},
                       {"tries", meshing::surface_tries_json(result)},
                       {"kept_try", result.kept_iteration + 1},
                       {"organs_written", written.size()},
                       {"organs_failed", failures.size()},
                       {"wall_s", result.seconds},
                       {"organs", organ_reports}});
    std::cout << fmt::format("mean edge {:.2f} mm (sd {:.2f}) over {} boundary triangles, {:.2f} s\n",
                             quality.surface_edges_mm.mean, quality.surface_edges_mm.stddev,
                             result.complex.facets.size(), result.seconds);
    PROSTASIM_CHECK(failures.empty(), pipeline::InputError,
                    fmt::format("{}: {} of {} organ surfaces failed their checks and were not written "
                                "(the others were; see surfaces.json): {}",
                                labels_path, failures.size(), verdicts.size(), fmt::join(failures, "; ")));
  });
}
