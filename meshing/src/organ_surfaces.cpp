#include "prostasim/meshing/organ_surfaces.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstring>
#include <fstream>
#include <map>
#include <set>
#include <tuple>
#include <sstream>

#include <Eigen/Geometry>
#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/heartbeat.hpp"
#include "prostasim/pipeline/stage.hpp"

namespace prostasim::meshing {
namespace fs = std::filesystem;

std::vector<OrganSurface> organ_surfaces(const TetMesh& complex_nodes,
                                         const std::vector<LabelledFacet>& facets,
                                         const segmentation::OrganTable& organs) {
  std::vector<OrganSurface> out;
  for (const auto& organ : organs.organs()) {
    OrganSurface s;
    s.organ_id = organ.id;
    s.organ = organ.name;
    std::vector<std::array<int, 3>> triangles;
    for (const auto& f : facets) {
      if (f.inside_organ == organ.id) {
        triangles.push_back({f.nodes[0], f.nodes[1], f.nodes[2]});
        s.neighbour.push_back(f.outside_organ);
      } else if (f.outside_organ == organ.id) {
        triangles.push_back({f.nodes[0], f.nodes[2], f.nodes[1]});
        s.neighbour.push_back(f.inside_organ);
      }
    }
    OrganUmbrellas split = split_organ_umbrellas(triangles, complex_nodes, organ.id);
    s.triangles = std::move(split.triangles);
    for (int node : split.point_node) s.vertices.push_back(complex_nodes.nodes[node]);
    s.points_added = split.points_added + split_non_manifold_edges(s.vertices, s.triangles);
    s.crowded_edges = split.crowded_edge_sides;
    out.push_back(std::move(s));
  }
  return out;
}

SurfaceMeshResult mesh_organ_surfaces(const segmentation::LabelImage& labels, const segmentation::OrganTable& organs,
                                      const SurfaceSettings& settings, const std::string& source) {
  PROSTASIM_CHECK(settings.target_mean_edge_mm > 0, pipeline::UsageError,
                  fmt::format("edge length must be > 0 (got {})", settings.target_mean_edge_mm));
  PROSTASIM_CHECK(settings.max_iterations >= 1, pipeline::UsageError, "max_iterations must be >= 1");
  pipeline::Stopwatch watch;
  const double target = settings.target_mean_edge_mm;
  SurfaceMeshResult best;
  // Why 1/1.1: CGAL's facet size bounds the surface Delaunay ball radius; on label maps the mean
  // edge comes out about 10% longer than it. The loop corrects the ratio per organ.
  // No organ has its own facet distance at first: the mesher's thin-organ rule then gives thin
  // organs a tighter one (their boundary vertices stay on their voxels); an organ gets its own
  // only when its edges come out short.
  std::map<int, double> sizes, distances;
  for (const auto& organ : organs.organs()) sizes[organ.id] = target / 1.1;
  std::map<int, double> best_sizes, best_distances;
  // Unprotected curves where three regions meet occasionally come out pinched (a non-manifold
  // vertex) at one facet size and not at a slightly different one: a few extra tries.
  const int tries = settings.max_iterations + 3;
  for (int iteration = 0; iteration < tries; ++iteration) {
    pipeline::Stopwatch one;
    MeshCriteria criteria;
    criteria.facet_size_mm = target / 1.1;
    criteria.facet_distance_mm = settings.facet_distance_mm;
    criteria.facet_angle_deg = settings.facet_angle_deg;
    VolumeMeshResult complex = [&] {
      // CGAL gives no progress of its own (a try took 17-22 s wall on the 3D Slicer thorax maps
      // under load): a line after each 5 s of silence.
      const pipeline::Heartbeat heartbeat(settings.progress, [attempt = iteration + 1](double seconds) {
        return fmt::format("  try {}: meshing the complex, {:.0f} s so far", attempt, seconds);
      });
      return mesh_label_surfaces(labels, organs, criteria, settings.seed, source, sizes, distances);
    }();
    if (settings.progress)
      settings.progress(fmt::format("  try {}: {} boundary triangles meshed in {:.1f} s; checking each organ",
                                    iteration + 1, complex.facets.size(), one.seconds()));
    const std::vector<OrganSurface> cut = organ_surfaces(complex.mesh, complex.facets, organs);
    SurfaceIteration it;
    it.facet_size_mm = sizes;
    it.facet_distance_mm = distances;
    // The voxel volumes list every organ, so the quality has a row (and edges) for each.
    const MeshQuality quality = compute_mesh_quality(TetMesh{complex.mesh.nodes, {}, {}, {}},
                                                     complex.facets, complex.organ_voxel_volume_mm3);
    for (const auto& organ : organs.organs()) it.mean_edge_mm[organ.id] = 0.0;
    for (const auto& o : quality.organs) it.mean_edge_mm[o.id] = o.surface_edges_mm.mean;
    std::map<int, bool> volume_ok;
    for (const auto& surface : cut) {
      const SurfaceCheck check = check_surface(surface);
      const double voxel = complex.organ_voxel_volume_mm3.at(surface.organ_id);
      volume_ok[surface.organ_id] =
          voxel < 10000 || std::abs(check.enclosed_volume_mm3 / voxel - 1) <= settings.volume_tolerance;
      if (check.closed && !check.self_intersecting && volume_ok[surface.organ_id]) {
        ++it.sound_organs;
        if (check.manifold) ++it.manifold_organs;
      }
      it.worst_edge_error =
          std::max(it.worst_edge_error, std::abs(it.mean_edge_mm[surface.organ_id] / target - 1));
    }
    it.seconds = one.seconds();
    auto rank = [](const SurfaceIteration& i) {
      return std::make_tuple(i.sound_organs, i.manifold_organs, -i.worst_edge_error);
    };
    const bool better = best.kept_iteration < 0 || rank(it) > rank(best.iterations[best.kept_iteration]);
    best.iterations.push_back(it);
    if (better) {
      best.kept_iteration = iteration;
      best.complex = std::move(complex);
      best_sizes = sizes;
      best_distances = distances;
    }
    if (settings.progress) {
      double lo = std::numeric_limits<double>::max(), hi = 0;
      for (const auto& [id, edge] : it.mean_edge_mm) lo = std::min(lo, edge), hi = std::max(hi, edge);
      settings.progress(fmt::format(
          "  try {}: organ mean edges {:.2f}-{:.2f} mm, {} of {} organs closed ({} manifold), {:.1f} s",
          iteration + 1, lo, hi, it.sound_organs, cut.size(), it.manifold_organs, it.seconds));
    }
    const SurfaceIteration& kept = best.iterations[best.kept_iteration];
    const bool all_manifold = kept.manifold_organs == static_cast<int>(cut.size());
    const bool all_sound = kept.sound_organs == static_cast<int>(cut.size());
    if (all_manifold && kept.worst_edge_error <= settings.edge_tolerance) break;
    // Stalled: every organ sound and the last two tries no better than the kept one (on the 3D
    // Slicer thorax maps the lungs' and spine's edges stay near 3.1-3.8 mm however their sizes
    // grow; each further try there cost about 8 s of CPU for nothing).
    if (all_sound && iteration - best.kept_iteration >= 2) break;
    if (iteration >= settings.max_iterations - 1) {
      // The edge target is as close as it gets; nothing to unpinch (an organ that touches itself
      // is split there and sound: more sizes would not make it stop touching itself).
      if (all_manifold || all_sound) break;
      // Unpinching: the kept sizes, all scaled by a slightly different factor each try.
      const double factor = 1.0 + 0.02 * (iteration % 2 ? -1 : 1) * (iteration + 1);
      sizes = best_sizes;
      distances = best_distances;
      for (auto& [id, size] : sizes) size *= factor;
      continue;
    }
    // Each organ's own correction: f on the size, f^2 on the distance (an edge grows like the
    // size where the size bounds it, like the distance's square root where the distance does),
    // both bounded; the distance never above a third of the size (chords that far off the
    // boundary would cost the organ's volume, which the stage checks).
    for (auto& [id, size] : sizes) {
      const double edge = it.mean_edge_mm[id];
      if (edge <= 0) continue;
      const double f = target / edge;
      size = std::clamp(size * f, 0.3 * target, 3.0 * target);
      // An organ that lost too much volume gets a tighter distance whatever its edges.
      const double g = volume_ok[id] ? f * f : 0.7;
      const auto own = distances.find(id);
      if (own == distances.end() && (f <= 1.0 || !volume_ok[id])) continue;
      const double base = own == distances.end() ? settings.facet_distance_mm : own->second;
      distances[id] = std::clamp(base * g, 0.25 * settings.facet_distance_mm,
                                 std::max(settings.facet_distance_mm, size / 3.0));
    }
  }
  best.organ_facet_size_mm = best_sizes;
  best.organ_facet_distance_mm = best_distances;
  for (const auto& organ : organs.organs()) best.complex.mesh.organ_names[organ.id] = organ.name;
  best.surfaces = organ_surfaces(best.complex.mesh, best.complex.facets, organs);
  best.complex.mesh.tets.clear();
  best.complex.mesh.tet_organ.clear();
  best.seconds = watch.seconds();
  return best;
}

namespace {
void put_float(std::string& out, float value) {
  char bytes[4];
  std::memcpy(bytes, &value, 4);
  out.append(bytes, 4);
}
}  // namespace

void write_surface_stl(const fs::path& path, const OrganSurface& surface) {
  std::string out;
  std::string header = fmt::format("prostasim organ={} SPACE=RAS units=mm", surface.organ);
  header.resize(80, ' ');
  out += header;
  const std::uint32_t count = static_cast<std::uint32_t>(surface.triangles.size());
  char count_bytes[4];
  std::memcpy(count_bytes, &count, 4);
  out.append(count_bytes, 4);
  for (const auto& t : surface.triangles) {
    const Eigen::Vector3d& a = surface.vertices[t[0]];
    const Eigen::Vector3d& b = surface.vertices[t[1]];
    const Eigen::Vector3d& c = surface.vertices[t[2]];
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() > 0) n.normalize();
    for (int k = 0; k < 3; ++k) put_float(out, static_cast<float>(n[k]));
    for (const auto* p : {&a, &b, &c})
      for (int k = 0; k < 3; ++k) put_float(out, static_cast<float>((*p)[k]));
    out.append(2, '\0');
  }
  pipeline::write_text_atomic(path, out);
}

std::vector<std::array<Eigen::Vector3d, 3>> read_stl_triangles(const fs::path& path,
                                                               std::string* header) {
  const std::string bytes = pipeline::read_text_file(path);
  PROSTASIM_CHECK(bytes.size() >= 84, pipeline::InputError,
                  fmt::format("{}: too short for a binary STL", path.string()));
  std::uint32_t count = 0;
  std::memcpy(&count, bytes.data() + 80, 4);
  PROSTASIM_CHECK(bytes.size() == 84 + std::size_t(count) * 50, pipeline::InputError,
                  fmt::format("{}: binary STL size does not match its {} triangles", path.string(),
                              count));
  if (header) *header = bytes.substr(0, 80);
  std::vector<std::array<Eigen::Vector3d, 3>> triangles(count);
  for (std::uint32_t t = 0; t < count; ++t) {
    const char* record = bytes.data() + 84 + std::size_t(t) * 50 + 12;
    for (int v = 0; v < 3; ++v)
      for (int k = 0; k < 3; ++k) {
        float value;
        std::memcpy(&value, record + 12 * v + 4 * k, 4);
        triangles[t][v][k] = value;
      }
  }
  return triangles;
}

void write_surface_ply(const fs::path& path, const OrganSurface& surface) {
  std::ostringstream out;
  out.precision(10);
  out << "ply\nformat ascii 1.0\n"
      << "comment SPACE=RAS\n"
      << "comment prostasim organ " << surface.organ << ", world millimetres\n"
      << "element vertex " << surface.vertices.size() << "\n"
      << "property double x\nproperty double y\nproperty double z\n"
      << "element face " << surface.triangles.size() << "\n"
      << "property list uchar int vertex_indices\nend_header\n";
  for (const auto& v : surface.vertices) out << v.x() << ' ' << v.y() << ' ' << v.z() << '\n';
  for (const auto& t : surface.triangles) out << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << '\n';
  pipeline::write_text_atomic(path, out.str());
}

void write_surfaces_vtp(const fs::path& path, const std::vector<OrganSurface>& surfaces) {
  std::size_t points = 0, polys = 0;
  for (const auto& s : surfaces) points += s.vertices.size(), polys += s.triangles.size();
  std::ostringstream out;
  out.precision(10);
  out << "<?xml version=\"1.0\"?>\n"
         "<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
         "  <PolyData>\n"
         "    <FieldData>\n"
         // "SPACE" = "RAS" as a VTK string array (characters as bytes, NUL-terminated): the tag
         // 3D Slicer reads from VTP field data.
         "      <DataArray type=\"String\" Name=\"SPACE\" NumberOfTuples=\"1\" format=\"ascii\">"
         "82 65 83 0</DataArray>\n"
         "    </FieldData>\n";
  out << fmt::format("    <Piece NumberOfPoints=\"{}\" NumberOfPolys=\"{}\">\n", points, polys);
  out << "      <Points>\n        <DataArray type=\"Float64\" NumberOfComponents=\"3\" "
         "format=\"ascii\">\n";
  for (const auto& s : surfaces)
    for (const auto& v : s.vertices) out << v.x() << ' ' << v.y() << ' ' << v.z() << '\n';
  out << "        </DataArray>\n      </Points>\n      <Polys>\n"
         "        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
  std::size_t base = 0;
  for (const auto& s : surfaces) {
    for (const auto& t : s.triangles)
      out << base + t[0] << ' ' << base + t[1] << ' ' << base + t[2] << '\n';
    base += s.vertices.size();
  }
  out << "        </DataArray>\n        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n";
  for (std::size_t i = 1; i <= polys; ++i) out << 3 * i << '\n';
  out << "        </DataArray>\n      </Polys>\n      <CellData Scalars=\"organ\">\n"
         "        <DataArray type=\"Int32\" Name=\"organ\" format=\"ascii\">\n";
  for (const auto& s : surfaces)
    for (std::size_t t = 0; t < s.triangles.size(); ++t) out << s.organ_id << '\n';
  out << "        </DataArray>\n"
         "        <DataArray type=\"Int32\" Name=\"neighbour_organ\" format=\"ascii\">\n";
  for (const auto& s : surfaces)
    for (int n : s.neighbour) out << n << '\n';
  out << "        </DataArray>\n      </CellData>\n    </Piece>\n  </PolyData>\n</VTKFile>\n";
  pipeline::write_text_atomic(path, out.str());
}

}  // namespace prostasim::meshing
