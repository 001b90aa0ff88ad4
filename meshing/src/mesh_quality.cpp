#include "prostasim/meshing/mesh_quality.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include <Eigen/Geometry>
#include <fmt/format.h>

namespace prostasim::meshing {
namespace {
constexpr double pi = 3.14159265358979323846;

nlohmann::json to_json(const LengthStats& s) {
  return {{"count", s.count}, {"min", s.min}, {"max", s.max}, {"mean", s.mean},
          {"stddev", s.stddev}};
}

void add_edges(const std::array<int, 3>& t, std::set<std::pair<int, int>>& edges) {
  for (int k = 0; k < 3; ++k) {
    const int a = t[k], b = t[(k + 1) % 3];
    edges.insert({std::min(a, b), std::max(a, b)});
  }
}

LengthStats edge_stats(const TetMesh& mesh, const std::set<std::pair<int, int>>& edges) {
  std::vector<double> lengths;
  lengths.reserve(edges.size());
  for (const auto& [a, b] : edges) lengths.push_back((mesh.nodes[a] - mesh.nodes[b]).norm());
  return length_stats(lengths);
}
}  // namespace

double signed_tet_volume(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                         const Eigen::Vector3d& c, const Eigen::Vector3d& d) {
  return (b - a).dot((c - a).cross(d - a)) / 6.0;
}

std::array<double, 6> dihedral_angles_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                          const Eigen::Vector3d& c, const Eigen::Vector3d& d) {
  const std::array<Eigen::Vector3d, 4> p{a, b, c, d};
  // Face k is opposite vertex k; its normal points away from vertex k (outward).
  std::array<Eigen::Vector3d, 4> n;
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector3d& q0 = p[(k + 1) % 4];
    const Eigen::Vector3d& q1 = p[(k + 2) % 4];
    const Eigen::Vector3d& q2 = p[(k + 3) % 4];
    Eigen::Vector3d normal = (q1 - q0).cross(q2 - q0);
    if (normal.dot(p[k] - q0) > 0) normal = -normal;
    const double length = normal.norm();
    n[k] = length > 0 ? Eigen::Vector3d(normal / length) : Eigen::Vector3d::Zero();
  }
  // The edge (i, j) is shared by the faces opposite the two other vertices k, l; the interior
  // dihedral angle is pi minus the angle between their outward normals.
  const int edges[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};
  std::array<double, 6> angles{};
  for (int e = 0; e < 6; ++e) {
    int others[2], m = 0;
    for (int v = 0; v < 4; ++v)
      if (v != edges[e][0] && v != edges[e][1]) others[m++] = v;
    const double cosine = std::clamp(n[others[0]].dot(n[others[1]]), -1.0, 1.0);
    angles[e] = 180.0 - std::acos(cosine) * 180.0 / pi;
  }
  return angles;
}

double radius_ratio(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                    const Eigen::Vector3d& d) {
  const Eigen::Vector3d u = b - a, v = c - a, w = d - a;
  const double six_volume = std::abs(u.dot(v.cross(w)));
  if (six_volume <= 0) return 0.0;
  const double area = 0.5 * (u.cross(v).norm() + v.cross(w).norm() + w.cross(u).norm() +
                             (c - b).cross(d - b).norm());
  const double inradius = (six_volume / 2.0) / area;  // 3V / A
  const Eigen::Vector3d centre_offset =
      (u.squaredNorm() * v.cross(w) + v.squaredNorm() * w.cross(u) + w.squaredNorm() * u.cross(v)) /
      six_volume / 2.0;
  const double circumradius = centre_offset.norm();
  return 3.0 * inradius / circumradius;
}

LengthStats length_stats(const std::vector<double>& values) {
  LengthStats s;
  s.count = static_cast<long long>(values.size());
  if (values.empty()) return s;
  s.min = *std::min_element(values.begin(), values.end());
  s.max = *std::max_element(values.begin(), values.end());
  double sum = 0;
  for (double v : values) sum += v;
  s.mean = sum / double(values.size());
  double sq = 0;
  for (double v : values) sq += (v - s.mean) * (v - s.mean);
  s.stddev = std::sqrt(sq / double(values.size()));
  return s;
}

MeshQuality compute_mesh_quality(const TetMesh& mesh, const std::vector<LabelledFacet>& facets,
                                 const std::map<int, double>& organ_voxel_volume_mm3) {
  MeshQuality q;
  q.nodes = static_cast<long long>(mesh.node_count());
  q.tets = static_cast<long long>(mesh.tet_count());
  q.boundary_facets = static_cast<long long>(facets.size());
  q.dihedral_histogram.assign(18, 0);
  q.radius_ratio_histogram.assign(10, 0);
  q.min_dihedral_deg = 180;
  q.min_radius_ratio = 1;
  std::map<int, OrganMeshQuality> organs;
  double dihedral_sum = 0, ratio_sum = 0;
  for (std::size_t t = 0; t < mesh.tets.size(); ++t) {
    const auto& tet = mesh.tets[t];
    const auto& a = mesh.nodes[tet[0]];
    const auto& b = mesh.nodes[tet[1]];
    const auto& c = mesh.nodes[tet[2]];
    const auto& d = mesh.nodes[tet[3]];
    const double volume = signed_tet_volume(a, b, c, d);
    if (volume <= 0) ++q.inverted;
    OrganMeshQuality& organ = organs[mesh.tet_organ[t]];
    ++organ.tets;
    organ.volume_mm3 += volume;
    const auto angles = dihedral_angles_deg(a, b, c, d);
    const double smallest = *std::min_element(angles.begin(), angles.end());
    for (double angle : angles) {
      q.min_dihedral_deg = std::min(q.min_dihedral_deg, angle);
      q.max_dihedral_deg = std::max(q.max_dihedral_deg, angle);
      dihedral_sum += angle;
      ++q.dihedral_histogram[std::clamp(int(angle / 10.0), 0, 17)];
    }
    if (smallest < 5) ++q.tets_below_5_deg;
    if (smallest < 10) ++q.tets_below_10_deg;
    if (smallest < 12) ++q.tets_below_12_deg;
    const double ratio = radius_ratio(a, b, c, d);
    q.min_radius_ratio = std::min(q.min_radius_ratio, ratio);
    q.max_radius_ratio = std::max(q.max_radius_ratio, ratio);
    ratio_sum += ratio;
    ++q.radius_ratio_histogram[std::clamp(int(ratio * 10.0), 0, 9)];
  }
  if (q.tets > 0) {
    q.mean_dihedral_deg = dihedral_sum / double(6 * q.tets);
    q.mean_radius_ratio = ratio_sum / double(q.tets);
  } else {
    q.min_dihedral_deg = q.min_radius_ratio = 0;
  }

  std::set<std::pair<int, int>> all_edges;
  std::map<int, std::set<std::pair<int, int>>> organ_edges;
  for (const auto& f : facets) {
    add_edges(f.nodes, all_edges);
    if (f.inside_organ != 0) add_edges(f.nodes, organ_edges[f.inside_organ]);
    if (f.outside_organ != 0) add_edges(f.nodes, organ_edges[f.outside_organ]);
  }
  q.surface_edges_mm = edge_stats(mesh, all_edges);
  for (const auto& [id, volume] : organ_voxel_volume_mm3) organs[id].voxel_volume_mm3 = volume;
  for (auto& [id, organ] : organs) {
    organ.id = id;
    const auto name = mesh.organ_names.find(id);
    organ.name = name == mesh.organ_names.end() ? fmt::format("label_{}", id) : name->second;
    if (organ.voxel_volume_mm3 > 0)
      organ.volume_error = (organ.volume_mm3 - organ.voxel_volume_mm3) / organ.voxel_volume_mm3;
    organ.surface_edges_mm = edge_stats(mesh, organ_edges[id]);
    q.organs.push_back(organ);
  }
  return q;
}

nlohmann::json to_json(const MeshQuality& q) {
  nlohmann::json organs = nlohmann::json::array();
  for (const auto& o : q.organs)
    organs.push_back({{"id", o.id},
                      {"organ", o.name},
                      {"tets", o.tets},
                      {"volume_mm3", o.volume_mm3},
                      {"voxel_volume_mm3", o.voxel_volume_mm3},
                      {"volume_error_relative", o.volume_error},
                      {"surface_edge_length_mm", to_json(o.surface_edges_mm)}});
  return {{"nodes", q.nodes},
          {"tets", q.tets},
          {"boundary_facets", q.boundary_facets},
          {"inverted_tets", q.inverted},
          {"dihedral_angle_deg",
           {{"min", q.min_dihedral_deg},
            {"max", q.max_dihedral_deg},
            {"mean", q.mean_dihedral_deg},
            {"histogram_bin_width_deg", 10},
            {"histogram", q.dihedral_histogram},
            {"tets_below_5_deg", q.tets_below_5_deg},
            {"tets_below_10_deg", q.tets_below_10_deg},
            {"tets_below_12_deg", q.tets_below_12_deg}}},
          {"radius_ratio",
           {{"definition", "3 * inradius / circumradius (1 = regular tetrahedron)"},
            {"min", q.min_radius_ratio},
            {"mean", q.mean_radius_ratio},
            {"max", q.max_radius_ratio},
            {"histogram_bin_width", 0.1},
            {"histogram", q.radius_ratio_histogram}}},
          {"surface_edge_length_mm", to_json(q.surface_edges_mm)},
          {"organs", organs}};
}

std::string quality_summary_text(const MeshQuality& q) {
  std::ostringstream out;
  out << fmt::format("nodes {}, tetrahedra {}, boundary triangles {}, inverted {}\n", q.nodes,
                     q.tets, q.boundary_facets, q.inverted);
  out << fmt::format("dihedral angle: min {:.2f} deg, max {:.2f} deg, mean {:.2f} deg; tets with "
                     "an angle below 5/10/12 deg: {}/{}/{}\n",
                     q.min_dihedral_deg, q.max_dihedral_deg, q.mean_dihedral_deg,
                     q.tets_below_5_deg, q.tets_below_10_deg, q.tets_below_12_deg);
  out << "dihedral histogram (10 deg bins):";
  for (auto n : q.dihedral_histogram) out << ' ' << n;
  out << fmt::format("\nradius ratio: min {:.3f}, mean {:.3f}, max {:.3f}\n", q.min_radius_ratio,
                     q.mean_radius_ratio, q.max_radius_ratio);
  out << fmt::format("surface edges: mean {:.2f} mm, sd {:.2f}, min {:.2f}, max {:.2f}\n",
                     q.surface_edges_mm.mean, q.surface_edges_mm.stddev, q.surface_edges_mm.min,
                     q.surface_edges_mm.max);
  out << fmt::format("{:<12} {:>7} {:>12} {:>12} {:>8} {:>10}\n", "organ", "tets", "volume_cm3",
                     "voxels_cm3", "error_%", "edge_mm");
  for (const auto& o : q.organs)
    out << fmt::format("{:<12} {:>7} {:>12.2f} {:>12.2f} {:>8.2f} {:>10.2f}\n", o.name, o.tets,
                       o.volume_mm3 / 1000, o.voxel_volume_mm3 / 1000, o.volume_error * 100,
                       o.surface_edges_mm.mean);
  return out.str();
}

}  // namespace prostasim::meshing
