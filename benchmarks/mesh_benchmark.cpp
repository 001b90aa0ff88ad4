// Meshing benchmark on a label map (by default the phantom): our CGAL mesher without and with
// optimisation, and gmsh's 3-D mesher on the same organ surfaces at a similar element count.
// Each configuration runs in a child process so its peak memory is its own.
//   build/bin/prostasim-phantom --out-dir /tmp/phantom
//   build/bench/mesh_benchmark --labels /tmp/phantom/labels.nii.gz --organs /tmp/phantom/organs.csv
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/meshing/mesh_quality.hpp"
#include "prostasim/meshing/peer_mesher.hpp"
#include "prostasim/meshing/volume_mesher.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "prostasim/segmentation/nifti_io.hpp"

using namespace prostasim;
namespace fs = std::filesystem;

namespace {

struct Row {
  std::string name;
  double seconds = 0, peak_mib = 0;
  nlohmann::json quality;
};

// Runs `work` in a child; the child writes a JSON object; the parent adds the child's peak RSS.
Row in_child(const std::string& name, const std::function<nlohmann::json()>& work) {
  const fs::path file = fs::temp_directory_path() / fmt::format("mesh_bench_{}_{}.json", ::getpid(), name.size());
  const pid_t pid = ::fork();
  if (pid == 0) {
    int code = 0;
    try {
      std::ofstream(file) << work().dump();
    } catch (const std::exception& e) {
      std::cerr << name << ": " << e.what() << "\n";
      code = 1;
    } catch (const std::string& e) {  // gmsh 4.8 throws its error message as a string
      std::cerr << name << ": " << e << "\n";
      code = 1;
    }
    std::_Exit(code);
  }
  int status = 0;
  rusage usage{};
  ::wait4(pid, &status, 0, &usage);
  Row row;
  row.name = name;
  row.peak_mib = usage.ru_maxrss / 1024.0;
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) {
    const nlohmann::json j = pipeline::read_json_file(file);
    row.seconds = j.at("seconds");
    row.quality = j.at("quality");
  }
  fs::remove(file);
  return row;
}

nlohmann::json quality_json(const meshing::TetMesh& mesh, const std::vector<meshing::LabelledFacet>& facets,
                            const std::map<int, double>& voxels) {
  return to_json(meshing::compute_mesh_quality(mesh, facets, voxels));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Meshing benchmark: CGAL (ours) against gmsh on the same surfaces"};
  std::string labels_path, organs_path, out_json;
  app.add_option("--labels", labels_path, "label map")->required();
  app.add_option("--organs", organs_path, "organ table")->required();
  app.add_option("--json", out_json, "also write the figures here");
  CLI11_PARSE(app, argc, argv);
  const segmentation::LabelImage labels = segmentation::read_label_image(labels_path);
  const segmentation::OrganTable organs = segmentation::OrganTable::read_csv(organs_path);
  const meshing::MeshSettings settings;

  std::vector<Row> rows;
  const bool peer_only = std::getenv("MESH_BENCH_PEER_ONLY") != nullptr;
  if (!peer_only) rows.push_back(in_child("CGAL Mesh_3, no optimisation", [&] {
    pipeline::Stopwatch w;
    const auto r = meshing::mesh_label_image(labels, organs, settings, labels_path, false);
    const double s = w.seconds();
    return nlohmann::json{{"seconds", s}, {"quality", quality_json(r.mesh, r.facets, r.organ_voxel_volume_mm3)}};
  }));
  if (!peer_only) rows.push_back(in_child("CGAL Mesh_3, perturb + exude (default rounds)", [&] {
    pipeline::Stopwatch w;
    const auto r = meshing::mesh_label_image(labels, organs, settings, labels_path, true);
    const double s = w.seconds();
    return nlohmann::json{{"seconds", s}, {"quality", quality_json(r.mesh, r.facets, r.organ_voxel_volume_mm3)}};
  }));
  if (!peer_only) rows.push_back(in_child("CGAL Mesh_3, lloyd + odt + perturb + exude", [&] {
    meshing::MeshSettings s = settings;
    s.optimisation.lloyd = s.optimisation.odt = true;
    pipeline::Stopwatch w;
    const auto r = meshing::mesh_label_image(labels, organs, s, labels_path, true);
    const double sec = w.seconds();
    return nlohmann::json{{"seconds", sec}, {"quality", quality_json(r.mesh, r.facets, r.organ_voxel_volume_mm3)}};
  }));
  // The peer fills the boundary complex of our unoptimised mesh (the organ surfaces), with the
  // largest interior size chosen (outside the timing) so the count is near ours.
  for (const bool optimise : {true}) {
    rows.push_back(in_child("gmsh 4.8 Delaunay 3-D on the same surfaces", [&] {
      const auto ours = meshing::mesh_label_image(labels, organs, settings, labels_path, false);
      const double target = double(ours.mesh.tet_count());
      double size = 8.0, best_size = size, best_error = 1e9;
      meshing::PeerMeshResult best;
      for (int trial = 0; trial < 5; ++trial) {
        meshing::PeerMeshResult peer = meshing::mesh_surfaces_with_gmsh(ours.mesh, ours.facets, size, optimise);
        const double error = double(peer.mesh.tet_count()) / target - 1;
        if (std::abs(error) < best_error) best_error = std::abs(error), best_size = size, best = peer;
        if (std::abs(error) < 0.03) break;
        size *= std::cbrt(1 + error);
        std::cerr << "  gmsh MeshSizeMax " << best_size << " mm: " << peer.mesh.tet_count() << " tets\n";
      }
      nlohmann::json q = quality_json(best.mesh, {}, ours.organ_voxel_volume_mm3);
      q["gmsh_mesh_size_max_mm"] = best_size;
      q["reoriented_by_us"] = best.reoriented;
      return nlohmann::json{{"seconds", best.seconds}, {"quality", q}};
    }));
  }

  std::cout << "| mesher | wall time s | peak MiB | tets | nodes | min dihedral deg | max dihedral deg "
               "| tets < 10 deg | mean radius ratio | min radius ratio | inverted |\n"
               "|---|---|---|---|---|---|---|---|---|---|---|\n";
  nlohmann::json all = nlohmann::json::array();
  for (const auto& r : rows) {
    if (r.quality.is_null()) {
      std::cout << "| " << r.name << " | failed |\n";
      continue;
    }
    const auto& q = r.quality;
    std::cout << fmt::format("| {} | {:.2f} | {:.0f} | {} | {} | {:.2f} | {:.2f} | {} | {:.3f} | {:.3f} | {} |\n",
                             r.name, r.seconds, r.peak_mib, q["tets"].get<long long>(),
                             q["nodes"].get<long long>(), q["dihedral_angle_deg"]["min"].get<double>(),
                             q["dihedral_angle_deg"]["max"].get<double>(),
                             q["dihedral_angle_deg"]["tets_below_10_deg"].get<long long>(),
                             q["radius_ratio"]["mean"].get<double>(), q["radius_ratio"]["min"].get<double>(),
                             q["inverted_tets"].get<long long>());
    all.push_back({{"mesher", r.name}, {"seconds", r.seconds}, {"peak_memory_mib", r.peak_mib}, {"quality", q}});
  }
  std::cout << "\nper-organ volume error (%), ours default:";
  if (rows.size() > 1 && !rows[1].quality.is_null())
    for (const auto& o : rows[1].quality["organs"])
      std::cout << fmt::format(" {} {:+.2f}", o["organ"].get<std::string>(),
                               100 * o["volume_error_relative"].get<double>());
  std::cout << "\n";
  if (!out_json.empty()) pipeline::write_json_atomic(out_json, all);
  return 0;
}
