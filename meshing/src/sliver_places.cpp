#include "sliver_places.hpp"

#include <algorithm>
#include <array>
#include <map>
#include <set>

#include <fmt/format.h>

namespace prostasim::meshing::detail {

void describe_sliver_places(std::vector<SliverReport>& slivers, const VolumeMeshResult& result) {
  const TetMesh& m = result.mesh;
  std::map<int, std::set<int>> materials;  // node of a sliver -> organs around it (0 = outside)
  for (const auto& s : slivers)
    for (const int node : m.tets[static_cast<std::size_t>(s.tet)]) materials[node];
  for (std::size_t t = 0; t < m.tets.size(); ++t)
    for (const int node : m.tets[t])
      if (const auto it = materials.find(node); it != materials.end()) it->second.insert(m.tet_organ[t]);
  std::set<std::array<int, 3>> boundary_faces;
  std::set<int> boundary_nodes, box_nodes;
  for (const auto& f : result.facets) {
    std::array<int, 3> key = f.nodes;
    std::sort(key.begin(), key.end());
    boundary_faces.insert(key);
    for (const int node : f.nodes) {
      boundary_nodes.insert(node);
      if (f.on_image_box) box_nodes.insert(node);
      if (f.outside_organ == 0)
        if (const auto it = materials.find(node); it != materials.end()) it->second.insert(0);
    }
  }
  for (auto& s : slivers) {
    const auto& tet = m.tets[static_cast<std::size_t>(s.tet)];
    for (int i = 0; i < 4; ++i) {
      std::array<int, 3> key{tet[(i + 1) % 4], tet[(i + 2) % 4], tet[(i + 3) % 4]};
      std::sort(key.begin(), key.end());
      s.boundary_faces += boundary_faces.count(key) ? 1 : 0;
      s.boundary_vertices += boundary_nodes.count(tet[i]) ? 1 : 0;
      s.on_image_box = s.on_image_box || box_nodes.count(tet[i]) > 0;
      s.materials_at_vertices = std::max(s.materials_at_vertices, static_cast<int>(materials[tet[i]].size()));
    }
    if (s.boundary_faces == 4)
      s.place = fmt::format("a one-tetrahedron island of {} (all 4 faces on its boundary)", s.organ);
    else if (s.boundary_vertices > 0)
      s.place = fmt::format("at the {} boundary ({} of 4 vertices and {} of 4 faces on organ boundaries)",
                            s.organ, s.boundary_vertices, s.boundary_faces);
    else
      s.place = fmt::format("inside {}", s.organ);
    if (s.materials_at_vertices >= 3)
      s.place += fmt::format(", at a junction of {} materials", s.materials_at_vertices);
    if (s.on_image_box) s.place += ", on the image's box";
  }
}

}  // namespace prostasim::meshing::detail
