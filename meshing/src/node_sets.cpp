#include "prostasim/meshing/node_sets.hpp"

#include <set>

namespace prostasim::meshing {

std::map<std::string, std::vector<std::array<int, 3>>> boundary_triangle_groups(
    const std::vector<LabelledFacet>& facets, const segmentation::OrganTable& organs) {
  std::map<std::string, std::vector<std::array<int, 3>>> groups;
  auto& lumen = groups["rectal_lumen"];
  auto& outer = groups["outer_boundary"];
  const segmentation::Organ* wall = organs.find_by_name("rectal_wall");
  for (const auto& f : facets) {
    if (f.outside_organ != 0) continue;
    const bool is_lumen = wall != nullptr && f.inside_organ == wall->id && !f.on_image_box;
    (is_lumen ? lumen : outer).push_back(f.nodes);
  }
  for (const auto& organ : organs.organs()) {
    if (organ.kind != segmentation::OrganKind::rigid) continue;
    auto& surface = groups["rigid:" + organ.name];
    for (const auto& f : facets)
      if (f.inside_organ == organ.id || f.outside_organ == organ.id) surface.push_back(f.nodes);
  }
  return groups;
}

NodeSets build_node_sets(const TetMesh& mesh, const std::vector<LabelledFacet>& facets,
                         const segmentation::OrganTable& organs) {
  NodeSets out;
  for (const auto& organ : organs.organs()) {
    if (organ.kind != segmentation::OrganKind::rigid) continue;
    std::set<int> nodes;
    for (std::size_t t = 0; t < mesh.tets.size(); ++t)
      if (mesh.tet_organ[t] == organ.id) nodes.insert(mesh.tets[t].begin(), mesh.tets[t].end());
    out.sets["rigid:" + organ.name] = std::vector<int>(nodes.begin(), nodes.end());
  }
  const auto groups = boundary_triangle_groups(facets, organs);
  for (const char* name : {"rectal_lumen", "outer_boundary"}) {
    std::set<int> nodes;
    for (const auto& t : groups.at(name)) nodes.insert(t.begin(), t.end());
    out.sets[name] = std::vector<int>(nodes.begin(), nodes.end());
  }
  return out;
}

}  // namespace prostasim::meshing
