// prostasim-surface: one closed triangulated surface per organ, conforming at interfaces.
//   prostasim-surface --labels labels_clean.nii.gz --organs organs.csv --out-dir surfaces/
// Writes <out-dir>/<organ>.stl and .ply, surfaces.vtp (cell data "organ") and surfaces.json
// (Polygon_mesh_processing checks and edge statistics per organ). Coordinates: world mm, RAS,
// tagged SPACE=RAS in every file so 3D Slicer overlays them on the label map.
#include <cmath>
#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/meshing/mesh_quality.hpp"
#include "prostasim/meshing/organ_surfaces.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "prostasim/segmentation/nifti_io.hpp"
#include "prostasim/segmentation/organ_table.hpp"

#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;

int main(int argc, char** argv) {
  return run_stage("surface", [&] {
    // 1. Options.
    CLI::App app{"Per-organ closed surfaces of a cleaned label map"};
    std::string labels_path, organs_path, out_dir;
    SurfaceSettings settings;
    double volume_tolerance = 0.05;
    app.add_option("--labels", labels_path, "cleaned label map (canonical organ ids)")->required();
    app.add_option("--organs", organs_path, "organ table (id,organ,kind)")->required();
    app.add_option("--out-dir", out_dir, "folder for the surface files")->required();
    app.add_option("--edge-mm", settings.target_mean_edge_mm, "target mean triangle edge length");
    app.add_option("--edge-tolerance", settings.edge_tolerance, "relative tolerance on the mean");
    app.add_option("--facet-distance-mm", settings.facet_distance_mm, "max distance to boundary");
    app.add_option("--facet-angle-deg", settings.facet_angle_deg, "min triangle angle (<= 30)");
    app.add_option("--volume-tolerance", volume_tolerance,
                   "allowed relative difference of enclosed and voxel volume (organs > 10 cm^3)");
    app.add_option("--seed", settings.seed, "random seed");
    parse_stage_options(app, argc, argv);
    print_effective_options("surface", {{"labels", labels_path},
                                        {"organs", organs_path},
                                        {"out_dir", out_dir},
                                        {"edge_mm", settings.target_mean_edge_mm},
                                        {"edge_tolerance", settings.edge_tolerance},
                                        {"facet_distance_mm", settings.facet_distance_mm},
                                        {"facet_angle_deg", settings.facet_angle_deg},
                                        {"volume_tolerance", volume_tolerance},
                                        {"seed", settings.seed}});

    // 2. Read inputs.
    print_step("surface", 2, "Read the label map and the organ table");
    const LabelImage labels = read_label_image(labels_path);
    const OrganTable organs = OrganTable::read_csv(organs_path);

    // 3. Mesh the multi-material boundary complex to the target edge length.
    print_step("surface", 3, fmt::format("Triangulate organ boundaries (mean edge {} mm)",
                                         settings.target_mean_edge_mm));
    const SurfaceMeshResult result = mesh_organ_surfaces(labels, organs, settings, labels_path);
    for (const auto& [size, edge] : result.iterations)
      std::cout << fmt::format("  facet_size_mm {:.3f}: mean edge {:.3f} mm\n", size, edge);

    // 4. Check every surface (CGAL Polygon_mesh_processing) before writing anything.
    print_step("surface", 4, "Check closed, manifold, self-intersection, orientation, volume");
    const MeshQuality quality = compute_mesh_quality(result.complex.mesh, result.complex.facets,
                                                     result.complex.organ_voxel_volume_mm3);
    nlohmann::json organ_reports = nlohmann::json::array();
    std::vector<std::string> failures;
    std::cout << fmt::format("{:<12} {:>6} {:>7} {:>9} {:>7} {:>8} {:>10} {:>10} {:>7} {:>8}\n",
                             "organ", "closed", "manif.", "self-int", "outward", "triangl.",
                             "vol_cm3", "voxel_cm3", "err_%", "edge_mm");
    for (const auto& surface : result.surfaces) {
      const SurfaceCheck check = check_surface(surface);
      const double voxel = result.complex.organ_voxel_volume_mm3.at(surface.organ_id);
      const double error = (check.enclosed_volume_mm3 - voxel) / voxel;
      LengthStats edges;
      for (const auto& o : quality.organs)
        if (o.id == surface.organ_id) edges = o.surface_edges_mm;
      std::cout << fmt::format("{:<12} {:>6} {:>7} {:>9} {:>7} {:>8} {:>10.2f} {:>10.2f} {:>7.2f} {:>8.2f}\n",
                               surface.organ, check.closed, check.manifold, check.self_intersecting,
                               check.outward_oriented, surface.triangles.size(),
                               check.enclosed_volume_mm3 / 1000, voxel / 1000, error * 100, edges.mean);
      const bool volume_ok = voxel < 10000 || std::abs(error) <= volume_tolerance;
      if (!check.closed) failures.push_back(surface.organ + " is not closed");
      if (!check.manifold)
        failures.push_back(fmt::format("{} is not manifold ({} non-manifold vertices)",
                                       surface.organ, check.non_manifold_vertices));
      if (check.self_intersecting) failures.push_back(surface.organ + " self-intersects");
      if (check.closed && !check.outward_oriented)
        failures.push_back(surface.organ + " is not outward oriented");
      if (!volume_ok)
        failures.push_back(fmt::format("{} encloses {:.2f} cm^3 against {:.2f} cm^3 of voxels",
                                       surface.organ, check.enclosed_volume_mm3 / 1000, voxel / 1000));
      organ_reports.push_back({{"organ", surface.organ},
                               {"id", surface.organ_id},
                               {"triangles", surface.triangles.size()},
                               {"vertices", surface.vertices.size()},
                               {"closed", check.closed},
                               {"manifold", check.manifold},
                               {"non_manifold_vertices", check.non_manifold_vertices},
                               {"self_intersecting", check.self_intersecting},
                               {"outward_oriented", check.outward_oriented},
                               {"components", check.components},
                               {"enclosed_volume_mm3", check.enclosed_volume_mm3},
                               {"voxel_volume_mm3", voxel},
                               {"volume_error_relative", error},
                               {"edge_length_mm",
                                {{"mean", edges.mean}, {"stddev", edges.stddev},
                                 {"min", edges.min}, {"max", edges.max}}},
                               {"files", {surface.organ + ".stl", surface.organ + ".ply"}}});
    }
    if (!failures.empty()) {
      std::string message = "surface checks failed: ";
      for (std::size_t i = 0; i < failures.size(); ++i) message += (i ? "; " : "") + failures[i];
      throw InputError(fmt::format("{}: {}", labels_path, message));
    }

    // 5. Write the files.
    print_step("surface", 5, "Write STL, PLY, surfaces.vtp and surfaces.json");
    const fs::path out(out_dir);
    for (const auto& surface : result.surfaces) {
      write_surface_stl(out / (surface.organ + ".stl"), surface);
      write_surface_ply(out / (surface.organ + ".ply"), surface);
    }
    write_surfaces_vtp(out / "surfaces.vtp", result.surfaces);
    nlohmann::json report = {
        {"input", labels_path},
        {"coordinates", "world millimetres, RAS; STL header and PLY comment say SPACE=RAS, "
                        "surfaces.vtp has field data SPACE=RAS (3D Slicer reads these tags)"},
        {"target_mean_edge_mm", settings.target_mean_edge_mm},
        {"facet_size_mm", result.facet_size_mm},
        {"facet_distance_mm", settings.facet_distance_mm},
        {"facet_angle_deg", settings.facet_angle_deg},
        {"seed", settings.seed},
        {"mean_edge_mm", quality.surface_edges_mm.mean},
        {"edge_stddev_mm", quality.surface_edges_mm.stddev},
        {"conforming", "interfaces are shared triangles of one multi-material complex"},
        {"time_s", result.seconds},
        {"organs", organ_reports}};
    write_json_atomic(out / "surfaces.json", report);
    std::cout << fmt::format("mean edge {:.2f} mm (sd {:.2f}) over {} boundary triangles, {:.2f} s\n",
                             quality.surface_edges_mm.mean, quality.surface_edges_mm.stddev,
                             result.complex.facets.size(), result.seconds);
  });
}
