// Where an organ touches itself: one surface point per umbrella of the organ's own tetrahedra.
//
// An organ's boundary faces in one tetrahedral complex are an oriented closed 2-cycle, but where
// the organ touches itself along an edge (4, 6, ... of its faces meet there) or at a vertex
// (several fans of faces meet there; an adipose layer closing around another organ, common on
// real maps) the triangle set is not a manifold. CGAL's soup repair
// (PMP::duplicate_non_manifold_edges_in_polygon_soup) cannot know which faces belong together at
// such an edge: it cuts the faces apart there, and the surface is open (on the 3D Slicer thorax
// maps every organ came out "not closed" after it). The complex knows: the two faces that bound
// one wedge of the organ's tetrahedra around the edge belong together. Pairing them so (a walk
// through the organ's tetrahedra around the edge, no geometric predicate) and giving every fan of
// faces around a point its own copy of the point makes the surface a closed oriented 2-manifold
// with the same triangles, the copies at the same place (they touch, they do not cross).
#include <algorithm>
#include <cstdint>
#include <numeric>
#include <unordered_map>
#include <unordered_set>

#include "prostasim/meshing/organ_surfaces.hpp"

namespace prostasim::meshing {
namespace {
std::uint64_t edge_key(int a, int b) { return (std::uint64_t(std::uint32_t(a)) << 32) | std::uint32_t(b); }

int find(std::vector<int>& parent, int x) {
  while (parent[x] != x) x = parent[x] = parent[parent[x]];
  return x;
}
}  // namespace

OrganUmbrellas split_organ_umbrellas(const std::vector<std::array<int, 3>>& triangles, const TetMesh& complex,
                                     int organ_id) {
  OrganUmbrellas out;
  out.triangles = triangles;
  const int faces = static_cast<int>(triangles.size());
  // Directed half-edges a -> b of the faces (outward orientation: a closed 2-cycle has as many
  // a -> b as b -> a at every edge).
  std::unordered_map<std::uint64_t, std::vector<int>> half_edges;
  half_edges.reserve(3 * triangles.size());
  for (int f = 0; f < faces; ++f)
    for (int k = 0; k < 3; ++k) half_edges[edge_key(triangles[f][k], triangles[f][(k + 1) % 3])].push_back(f);

  // partner[3 f + k]: the face across edge k (t[k] -> t[k+1]) of face f, -1 unknown.
  std::vector<int> partner(3 * std::size_t(faces), -1);
  std::unordered_set<std::uint64_t> crowded;  // undirected edges (a < b) with more than two faces
  for (int f = 0; f < faces; ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = triangles[f][k], b = triangles[f][(k + 1) % 3];
      const auto forward = half_edges.find(edge_key(a, b));
      const auto back = half_edges.find(edge_key(b, a));
      if (back == half_edges.end()) continue;  // an open edge: nothing to pair
      if (forward->second.size() == 1 && back->second.size() == 1) partner[3 * f + k] = back->second[0];
      else crowded.insert(edge_key(std::min(a, b), std::max(a, b)));
    }

  if (!crowded.empty() && !complex.tets.empty()) {
    // The organ's tetrahedra around each crowded edge.
    std::unordered_map<std::uint64_t, std::vector<int>> around;
    for (std::size_t c = 0; c < complex.tets.size(); ++c) {
      if (complex.tet_organ[c] != organ_id) continue;
      const auto& t = complex.tets[c];
      for (int i = 0; i < 4; ++i)
        for (int j = i + 1; j < 4; ++j) {
          const std::uint64_t key = edge_key(std::min(t[i], t[j]), std::max(t[i], t[j]));
          if (crowded.count(key)) around[key].push_back(static_cast<int>(c));
        }
    }
    auto has = [&](int tet, int node) {
      const auto& t = complex.tets[tet];
      return std::find(t.begin(), t.end(), node) != t.end();
    };
    for (int f = 0; f < faces; ++f)
      for (int k = 0; k < 3; ++k) {
        const int a = triangles[f][k], b = triangles[f][(k + 1) % 3], c = triangles[f][(k + 2) % 3];
        const auto cells = around.find(edge_key(std::min(a, b), std::max(a, b)));
        if (partner[3 * f + k] >= 0 || cells == around.end()) continue;
        // From the organ's tetrahedron behind face abc, through the organ's tetrahedra sharing
        // edge ab, to the first face abd with no organ tetrahedron beyond: the wedge's other face.
        int tet = -1;
        for (int cell : cells->second)
          if (has(cell, c)) tet = cell;
        int entered = c;
        for (std::size_t step = 0; tet >= 0 && step <= cells->second.size(); ++step) {
          int d = -1;
          for (int n : complex.tets[tet])
            if (n != a && n != b && n != entered) d = n;
          int next = -1;
          for (int cell : cells->second)
            if (cell != tet && has(cell, d)) next = cell;
          if (next >= 0) {
            tet = next;
            entered = d;
            continue;
          }
          for (int g : half_edges[edge_key(b, a)]) {
            const auto& t = triangles[g];
            if (std::find(t.begin(), t.end(), d) != t.end()) partner[3 * f + k] = g;
          }
          break;
        }
        if (partner[3 * f + k] >= 0) ++out.crowded_edge_sides;
      }
    out.crowded_edge_sides /= 2;  // each pair found from both of its faces
  }

  // Corners joined across paired edges; each class of corners at one node is one fan: one point.
  std::vector<int> parent(3 * std::size_t(faces));
  std::iota(parent.begin(), parent.end(), 0);
  auto corner_of = [&](int g, int node) {
    for (int k = 0; k < 3; ++k)
      if (triangles[g][k] == node) return 3 * g + k;
    return -1;
  };
  for (int f = 0; f < faces; ++f)
    for (int k = 0; k < 3; ++k) {
      const int g = partner[3 * f + k];
      if (g < 0) continue;
      for (int end : {k, (k + 1) % 3}) {
        const int other = corner_of(g, triangles[f][end]);
        if (other >= 0) parent[find(parent, 3 * f + end)] = find(parent, other);
      }
    }
  // Points numbered by first use, so a surface with nothing to split keeps its numbering.
  std::unordered_map<int, int> point_of_class;
  std::unordered_set<int> nodes;
  for (int f = 0; f < faces; ++f)
    for (int k = 0; k < 3; ++k) {
      const auto [it, inserted] = point_of_class.emplace(find(parent, 3 * f + k), int(out.point_node.size()));
      if (inserted) out.point_node.push_back(triangles[f][k]);
      out.triangles[f][k] = it->second;
      nodes.insert(triangles[f][k]);
    }
  out.points_added = static_cast<long long>(out.point_node.size() - nodes.size());
  return out;
}

}  // namespace prostasim::meshing
