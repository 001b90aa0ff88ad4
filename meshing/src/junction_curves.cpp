#include "junction_curves.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <unordered_map>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Mesh_3/polylines_to_protect.h>

namespace prostasim::meshing::detail {
namespace {

// Doubled lattice coordinates: voxel centre (i, j, k) is (2i, 2j, 2k), so the centres of voxel
// squares and cubes are integers too and the same place always gets the same key (and point).
using Key = std::array<int, 3>;

struct KeyHash {
  std::size_t operator()(const Key& k) const {
    return (std::size_t(k[0]) * 73856093u) ^ (std::size_t(k[1]) * 19349663u) ^
           (std::size_t(k[2]) * 83492791u);
  }
};

// Up to four distinct labels of a voxel square, sorted; -1 where fewer.
using LabelSet = std::array<int, 4>;

template <std::size_t N>
int distinct_labels(const std::array<std::uint8_t, N>& values, LabelSet* set = nullptr) {
  std::array<int, N> seen{};
  int count = 0;
  for (const auto v : values)
    if (std::find(seen.begin(), seen.begin() + count, int(v)) == seen.begin() + count) seen[count++] = v;
  if (set) {
    set->fill(-1);
    std::sort(seen.begin(), seen.begin() + count);
    std::copy(seen.begin(), seen.begin() + std::min(count, 4), set->begin());
  }
  return count;
}

class JunctionGraph {
 public:
  int vertex(const Key& key) {
    const auto [it, inserted] = index_.emplace(key, static_cast<int>(keys_.size()));
    if (inserted) {
      keys_.push_back(key);
      adjacent_.emplace_back();
    }
    return it->second;
  }
  void edge(int a, int b) {
    auto& n = adjacent_[a];
    if (a == b || std::find(n.begin(), n.end(), b) != n.end()) return;
    n.push_back(b);
    adjacent_[b].push_back(a);
  }
  int size() const { return static_cast<int>(keys_.size()); }
  int degree(int v) const { return static_cast<int>(adjacent_[v].size()); }
  const std::vector<int>& adjacent(int v) const { return adjacent_[v]; }
  const Key& key(int v) const { return keys_[v]; }

 private:
  std::unordered_map<Key, int, KeyHash> index_;
  std::vector<Key> keys_;
  std::vector<std::vector<int>> adjacent_;
};

// Every 2x2x2 voxel cube with three or more labels: its faces with three or more labels carry a
// curve; two faces of the same three labels are joined directly, any other set through the cube's
// centre (where curves meet).
JunctionGraph trace_junctions(const LabelledVoxels& image) {
  const std::int64_t nx = image.dims[0], ny = image.dims[1], nz = image.dims[2];
  auto label = [&](std::int64_t i, std::int64_t j, std::int64_t k) -> std::uint8_t {
    if (i < 0 || j < 0 || k < 0 || i >= nx || j >= ny || k >= nz) return 0;
    return image.labels[static_cast<std::size_t>(i + nx * (j + ny * k))];
  };
  JunctionGraph graph;
  for (std::int64_t k = -1; k < nz; ++k)
    for (std::int64_t j = -1; j < ny; ++j)
      for (std::int64_t i = -1; i < nx; ++i) {
        std::array<std::uint8_t, 8> cube{};  // corner b = dx + 2 dy + 4 dz
        for (int b = 0; b < 8; ++b) cube[b] = label(i + (b & 1), j + ((b >> 1) & 1), k + ((b >> 2) & 1));
        if (std::all_of(cube.begin(), cube.end(), [&](std::uint8_t v) { return v == cube[0]; }) ||
            distinct_labels(cube) < 3)
          continue;
        const Key centre{int(2 * i + 1), int(2 * j + 1), int(2 * k + 1)};
        struct Face {
          Key key;
          LabelSet set;
          int labels;
        };
        std::vector<Face> faces;
        for (int axis = 0; axis < 3; ++axis)
          for (int side = 0; side < 2; ++side) {
            std::array<std::uint8_t, 4> square{};
            int n = 0;
            for (int b = 0; b < 8; ++b)
              if (((b >> axis) & 1) == side) square[n++] = cube[b];
            Face f;
            f.labels = distinct_labels(square, &f.set);
            if (f.labels < 3) continue;
            f.key = centre;
            f.key[axis] += side ? 1 : -1;
            faces.push_back(f);
          }
        if (faces.empty()) continue;
        if (faces.size() == 2 && faces[0].labels == 3 && faces[0].set == faces[1].set) {
          graph.edge(graph.vertex(faces[0].key), graph.vertex(faces[1].key));
          continue;
        }
        const int c = graph.vertex(centre);
        for (const auto& f : faces) graph.edge(c, graph.vertex(f.key));
      }
  return graph;
}

struct Chain {
  std::vector<int> vertices;  // first and last are the ends (equal for a closed curve)
  double length_mm = 0;
};

// Splits the graph into chains between vertices whose degree is not 2, plus closed loops.
std::vector<Chain> chains_of(const JunctionGraph& graph) {
  std::vector<Chain> chains;
  std::vector<char> interior_done(graph.size(), 0);
  auto terminal = [&](int v) { return graph.degree(v) != 2; };
  auto walk = [&](int start, int first) {
    Chain chain;
    chain.vertices = {start, first};
    int previous = start, current = first;
    while (!terminal(current) && current != start) {
      interior_done[current] = 1;
      const auto& n = graph.adjacent(current);
      const int next = n[0] == previous ? n[1] : n[0];
      chain.vertices.push_back(next);
      previous = current;
      current = next;
    }
    return chain;
  };
  for (int v = 0; v < graph.size(); ++v) {
    if (!terminal(v)) continue;
    for (const int n : graph.adjacent(v)) {
      // Each chain once: a direct edge from its smaller end, a longer one before its interior
      // is marked.
      if (terminal(n) ? n < v : interior_done[n]) continue;
      chains.push_back(walk(v, n));
    }
  }
  for (int v = 0; v < graph.size(); ++v)
    if (!terminal(v) && !interior_done[v]) {
      interior_done[v] = 1;
      chains.push_back(walk(v, graph.adjacent(v)[0]));
    }
  return chains;
}

int find_root(std::vector<int>& parent, int v) {
  while (parent[v] != v) v = parent[v] = parent[parent[v]];
  return v;
}

}  // namespace

std::vector<Polyline> junction_polylines(const LabelledVoxels& image, double min_length_mm,
                                         int smoothing_iterations) {
  const JunctionGraph graph = trace_junctions(image);
  auto position = [&](int v) {
    const Key& k = graph.key(v);
    return std::array<double, 3>{0.5 * k[0] * image.spacing_mm[0], 0.5 * k[1] * image.spacing_mm[1],
                                 0.5 * k[2] * image.spacing_mm[2]};
  };
  std::vector<Chain> chains = chains_of(graph);
  for (auto& chain : chains)
    for (std::size_t i = 1; i < chain.vertices.size(); ++i) {
      const auto a = position(chain.vertices[i - 1]), b = position(chain.vertices[i]);
      chain.length_mm += std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    }

  // Short pieces: between two nodes they are one node (contracted to the nodes' mean); a loose
  // end or a loop that short is voxel noise (dropped).
  std::vector<int> parent(graph.size());
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<char> keep(chains.size(), 1);
  for (std::size_t c = 0; c < chains.size(); ++c) {
    const Chain& chain = chains[c];
    if (chain.length_mm >= min_length_mm) continue;
    keep[c] = 0;
    const int a = chain.vertices.front(), b = chain.vertices.back();
    if (a != b && graph.degree(a) >= 3 && graph.degree(b) >= 3)
      parent[find_root(parent, a)] = find_root(parent, b);
  }
  std::vector<std::array<double, 3>> node_sum(graph.size(), {0, 0, 0});
  std::vector<int> node_count(graph.size(), 0);
  for (int v = 0; v < graph.size(); ++v) {
    if (graph.degree(v) == 2) continue;
    const int r = find_root(parent, v);
    const auto p = position(v);
    for (int a = 0; a < 3; ++a) node_sum[r][a] += p[a];
    ++node_count[r];
  }
  auto node_position = [&](int v) {
    const int r = find_root(parent, v);
    std::array<double, 3> p = node_sum[r];
    for (auto& x : p) x /= node_count[r];
    return p;
  };

  using Point = CGAL::Exact_predicates_inexact_constructions_kernel::Point_3;
  std::vector<std::vector<Point>> pieces;
  for (std::size_t c = 0; c < chains.size(); ++c) {
    if (!keep[c]) continue;
    const auto& v = chains[c].vertices;
    const bool closed = v.front() == v.back() && graph.degree(v.front()) == 2;
    std::vector<std::array<double, 3>> p(v.size());
    for (std::size_t i = 0; i < v.size(); ++i)
      p[i] = (i == 0 || i + 1 == v.size()) && !closed ? node_position(v[i]) : position(v[i]);
    // Why smooth: traced through voxel corners a slanted curve is a staircase, whose steps would
    // be acute corners to protect (balls far smaller than the facets).
    for (int it = 0; it < smoothing_iterations; ++it) {
      std::vector<std::array<double, 3>> q = p;
      for (std::size_t i = 1; i + 1 < p.size(); ++i)
        for (int a = 0; a < 3; ++a) q[i][a] = 0.5 * p[i][a] + 0.25 * (p[i - 1][a] + p[i + 1][a]);
      p = std::move(q);
    }
    std::vector<Point> piece;
    for (const auto& x : p) piece.emplace_back(x[0], x[1], x[2]);
    pieces.push_back(std::move(piece));
  }
  // CGAL merges the pieces where exactly two meet and splits them where curves meet or turn
  // sharply, so each polyline is one protected curve.
  std::vector<std::vector<Point>> merged;
  CGAL::polylines_to_protect(merged, pieces.begin(), pieces.end());
  std::vector<Polyline> out;
  for (const auto& polyline : merged) {
    if (polyline.size() < 2) continue;
    Polyline p;
    for (const auto& x : polyline) p.push_back({x.x(), x.y(), x.z()});
    out.push_back(std::move(p));
  }
  return out;
}

}  // namespace prostasim::meshing::detail
