#include "prostasim/contact/contact_surface.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <unordered_map>

#include <Eigen/Geometry>
#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::contact {
namespace {

struct FaceKey {
  std::array<int, 3> sorted;
  bool operator<(const FaceKey& o) const { return sorted < o.sorted; }
};

}  // namespace

std::vector<BoundaryTriangle> boundary_triangles(const meshing::TetMesh& mesh, const std::vector<int>& node_set,
                                                 const std::vector<int>& tets) {
  std::vector<char> in_set(mesh.nodes.size(), node_set.empty() ? 1 : 0);
  for (int n : node_set) {
    PROSTASIM_CHECK(n >= 0 && n < static_cast<int>(mesh.nodes.size()), pipeline::InputError,
                    "contact node set names node " + std::to_string(n) + " outside the mesh");
    in_set[n] = 1;
  }
  std::vector<int> elements = tets;
  if (elements.empty())
    for (std::size_t t = 0; t < mesh.tets.size(); ++t) elements.push_back(static_cast<int>(t));
  // Faces opposite corner c, ordered so that (b - a) x (c - a) points away from corner c for a
  // positively oriented tetrahedron.
  static const int faces[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  std::map<FaceKey, std::pair<int, BoundaryTriangle>> count;
  for (int t : elements) {
    const auto& tet = mesh.tets[t];
    for (const auto& f : faces) {
      BoundaryTriangle tri;
      tri.nodes = {tet[f[0]], tet[f[1]], tet[f[2]]};
      tri.tet = t;
      FaceKey key{tri.nodes};
      std::sort(key.sorted.begin(), key.sorted.end());
      auto [it, inserted] = count.try_emplace(key, 0, tri);
      ++it->second.first;
    }
  }
  std::vector<BoundaryTriangle> out;
  for (auto& [key, entry] : count) {
    if (entry.first != 1) continue;
    BoundaryTriangle tri = entry.second;
    if (!in_set[tri.nodes[0]] || !in_set[tri.nodes[1]] || !in_set[tri.nodes[2]]) continue;
    const Eigen::Vector3d& a = mesh.nodes[tri.nodes[0]];
    const Eigen::Vector3d cross = (mesh.nodes[tri.nodes[1]] - a).cross(mesh.nodes[tri.nodes[2]] - a);
    tri.area_mm2 = 0.5 * cross.norm();
    if (tri.area_mm2 <= 0.0) continue;
    tri.outward_normal = cross.normalized();
    out.push_back(tri);
  }
  return out;
}

std::vector<SurfacePoint> sample_surface_points(const meshing::TetMesh& mesh,
                                                const std::vector<BoundaryTriangle>& triangles,
                                                int subdivision, SurfaceShape shape) {
  PROSTASIM_CHECK(subdivision >= 1 && subdivision <= 16, pipeline::InputError,
                  "contact surface subdivision must be between 1 and 16");
  // A point is identified by its nodes and integer barycentric numerators (shared edges and
  // vertices then coincide exactly).
  std::map<std::vector<std::pair<int, int>>, int> index;
  std::vector<SurfacePoint> out;
  const int k = subdivision;
  for (const auto& tri : triangles)
    for (int i = 0; i <= k; ++i)
      for (int j = 0; j <= k - i; ++j) {
        const int l = k - i - j;
        std::vector<std::pair<int, int>> key;
        const int counts[3] = {i, j, l};
        for (int a = 0; a < 3; ++a)
          if (counts[a] > 0) key.emplace_back(tri.nodes[a], counts[a]);
        std::sort(key.begin(), key.end());
        auto [it, inserted] = index.try_emplace(key, static_cast<int>(out.size()));
        if (inserted) {
          SurfacePoint p;
          for (const auto& [node, c] : key) {
            p.nodes.push_back(node);
            p.weights.push_back(static_cast<double>(c) / k);
            p.position_mm += p.weights.back() * mesh.nodes[node];
          }
          out.push_back(p);
        }
        out[it->second].outward_normal += tri.area_mm2 * tri.outward_normal;
      }
  for (auto& p : out)
    if (p.outward_normal.norm() > 0) p.outward_normal.normalize();
  if (shape == SurfaceShape::curved) {
    // The nodes' normals weighted by the faces' angles at the node (not their areas: a node's
    // fan of unequal triangles, as a split of quadrilaterals makes, then still points along the
    // surface's own normal).
    std::unordered_map<int, Eigen::Vector3d> node_normal;
    for (const auto& tri : triangles)
      for (int a = 0; a < 3; ++a) {
        const Eigen::Vector3d& x = mesh.nodes[tri.nodes[a]];
        const Eigen::Vector3d e1 = mesh.nodes[tri.nodes[(a + 1) % 3]] - x;
        const Eigen::Vector3d e2 = mesh.nodes[tri.nodes[(a + 2) % 3]] - x;
        const double angle = std::atan2(e1.cross(e2).norm(), e1.dot(e2));
        auto [it, inserted] = node_normal.try_emplace(tri.nodes[a], Eigen::Vector3d::Zero());
        it->second += angle * tri.outward_normal;
      }
    for (auto& [node, n] : node_normal) n.normalize();
    for (auto& p : out) {
      if (p.nodes.size() == 1) continue;
      Eigen::Vector3d offset = Eigen::Vector3d::Zero();
      for (std::size_t a = 0; a < p.nodes.size(); ++a) {
        const Eigen::Vector3d& n = node_normal.at(p.nodes[a]);
        offset -= p.weights[a] * (p.position_mm - mesh.nodes[p.nodes[a]]).dot(n) * n;
      }
      p.position_mm += 0.5 * offset;
    }
  }
  return out;
}

SurfaceShape surface_shape_from_name(const std::string& name, const std::string& setting) {
  if (name == "facets") return SurfaceShape::facets;
  if (name == "curved") return SurfaceShape::curved;
  throw pipeline::InputError(fmt::format("{} \"{}\": give facets or curved", setting, name));
}

const char* surface_shape_name(SurfaceShape shape) { return shape == SurfaceShape::curved ? "curved" : "facets"; }

}  // namespace prostasim::contact
