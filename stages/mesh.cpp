// prostasim-mesh: a multi-material tetrahedral mesh of the cleaned label map (CGAL Mesh_3).
//   prostasim-mesh --labels labels_clean.nii.gz --organs organs.csv --out-dir mesh/
// Writes mesh.msh (gmsh MSH 4.1, physical groups named after organs), mesh.vtu (cell data
// "organ"), node_sets.json, mesh_quality.json and mesh_quality.txt. By default the cell size is
// chosen so the mesh has --target-tets tetrahedra (within --target-tolerance).
#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/meshing/mesh_io.hpp"
#include "prostasim/meshing/mesh_quality.hpp"
#include "prostasim/meshing/mesh_report.hpp"
#include "prostasim/meshing/node_sets.hpp"
#include "prostasim/meshing/simulate_memory_estimate.hpp"
#include "prostasim/meshing/volume_mesher.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/heartbeat.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "prostasim/segmentation/nifti_io.hpp"
#include "prostasim/segmentation/organ_table.hpp"

#include "mesh_options.hpp"
#include "parse_stage_options.hpp"

namespace fs = std::filesystem;
using namespace prostasim;

int main(int argc, char** argv) {
  return pipeline::run_stage("mesh", [&] {
    // 1. Options: one criteria struct, the optimisers, the seed.
    CLI::App app{"Tetrahedral multi-material mesh of a cleaned label map"};
    std::string labels_path, organs_path, out_dir;
    meshing::MeshSettings settings;
    const meshing::MeshCriteria& c = settings.criteria;
    const meshing::MeshOptimisation& o = settings.optimisation;
    bool optimise = true;
    app.add_option("--labels", labels_path, "cleaned label map (canonical organ ids)")->required();
    app.add_option("--organs", organs_path, "organ table (id,organ,kind)")->required();
    app.add_option("--out-dir", out_dir, "folder for the mesh files")->required();
    stages::add_mesh_options(app, settings, optimise);
    meshing::SimulateMemoryBudget memory_budget;
    app.add_option("--memory-warn-mib", memory_budget.warn_mib, "warn when simulating would need more");
    app.add_option("--memory-limit-mib", memory_budget.limit_mib, "refuse a mesh needing more to simulate");
    stages::parse_stage_options(app, argc, argv);
    nlohmann::json options = {{"labels", labels_path}, {"organs", organs_path},
                              {"out_dir", out_dir},    {"optimise", optimise},
                              {"seed", settings.seed},
                              {"memory_warn_mib", memory_budget.warn_mib},
                              {"memory_limit_mib", memory_budget.limit_mib}};
    options.update(to_json(c));
    options.update(to_json(o));
    pipeline::print_effective_options("mesh", options);
    validate(settings);
    PROSTASIM_CHECK(memory_budget.warn_mib > 0 && memory_budget.limit_mib > 0, pipeline::UsageError,
                    "--memory-warn-mib and --memory-limit-mib (pipeline.toml memory_warn_mib, "
                    "memory_limit_mib) must be > 0");

    // 2. Read the label map and the organ table.
    pipeline::print_step("mesh", 2, "Read the label map and the organ table");
    const segmentation::LabelImage labels = segmentation::read_label_image(labels_path);
    const segmentation::OrganTable organs = segmentation::OrganTable::read_csv(organs_path);

    // 3. Mesh (cell-size search, then one optimised mesh); every organ must get elements.
    pipeline::print_step("mesh", 3, c.cell_size_mm > 0 ? "Mesh with the given cell size"
                                             : fmt::format("Mesh to {} tetrahedra", c.target_tet_count));
    pipeline::Stopwatch watch;
    settings.progress = pipeline::print_progress_line;
    const meshing::VolumeMeshResult result = meshing::mesh_label_image(labels, organs, settings, labels_path, optimise);
    const double mesh_seconds = watch.seconds();
    for (std::size_t i = 0; i < result.slivers.size() && i < 5; ++i)
      std::cout << fmt::format("  warning: tet below min_dihedral_deg {} (worst first; all in mesh_quality.json): {} at ({:.1f}, {:.1f}, {:.1f}) mm, {:.2f} deg, {}\n",
                               o.min_dihedral_deg, result.slivers[i].organ, result.slivers[i].centroid_mm.x(),
                               result.slivers[i].centroid_mm.y(), result.slivers[i].centroid_mm.z(), result.slivers[i].min_dihedral_deg,
                               result.slivers[i].place);

    // 4. Quality, node sets, the simulation's memory estimate; refuse a mesh with inverted
    //    elements, or one too large to simulate, before writing anything.
    pipeline::print_step("mesh", 4, "Quality report, node sets, simulation memory estimate");
    const meshing::MeshQuality quality =
        meshing::compute_mesh_quality(result.mesh, result.facets, result.organ_voxel_volume_mm3);
    PROSTASIM_CHECK(quality.inverted == 0, pipeline::InternalError,
                    fmt::format("{} inverted tetrahedra in the mesh", quality.inverted));
    const meshing::NodeSets node_sets = meshing::build_node_sets(result.mesh, result.facets, organs);
    const std::string memory_warning =
        meshing::check_simulate_memory(quality.nodes, quality.tets, memory_budget, labels_path);
    if (!memory_warning.empty()) std::cout << "  warning: " << memory_warning << std::endl;
    const meshing::MeshRunFigures run{optimise, mesh_seconds, pipeline::peak_memory_mib(),
                             meshing::simulate_peak_memory_estimate_mib(quality.nodes)};
    const std::string summary = meshing::mesh_quality_summary(result, quality, node_sets, run);
    std::cout << summary;

    // 5. Write the files (each atomically); mesh.msh also holds the node sets' boundary triangles.
    pipeline::print_step("mesh", 5, "Write mesh.msh, mesh.vtu, node_sets.json, mesh_quality.json/.txt");
    const fs::path out(out_dir);
    meshing::write_mesh_msh(out / "mesh.msh", result.mesh, meshing::boundary_triangle_groups(result.facets, organs));
    meshing::write_mesh_vtu(out / "mesh.vtu", result.mesh);
    meshing::write_node_sets(out / "node_sets.json", node_sets);
    pipeline::write_text_atomic(out / "mesh_quality.txt", summary);
    pipeline::write_json_atomic(out / "mesh_quality.json",
                      meshing::mesh_quality_report(labels_path, settings, result, quality, node_sets, run));
  });
}
