#include "prostasim/meshing/node_sets.hpp"

#include <set>

namespace prostasim {

NodeSets build_node_sets(const TetMesh& mesh, const std::vector<LabelledFacet>& facets,
                         const OrganTable& organs) {
  NodeSets out;
  for (const auto& organ : organs.organs()) {
    if (organ.kind != OrganKind::rigid) continue;
    std::set<int> nodes;
    for (std::size_t t = 0; t < mesh.tets.size(); ++t)
      if (mesh.tet_organ[t] == organ.id) nodes.insert(mesh.tets[t].begin(), mesh.tets[t].end());
    out.sets["rigid:" + organ.name] = std::vector<int>(nodes.begin(), nodes.end());
  }
  const Organ* wall = organs.find_by_name("rectal_wall");
  std::set<int> lumen, outer;
  for (const auto& f : facets) {
    if (f.outside_organ != 0) continue;
    const bool is_lumen = wall != nullptr && f.inside_organ == wall->id && !f.on_image_box;
    (is_lumen ? lumen : outer).insert(f.nodes.begin(), f.nodes.end());
  }
  out.sets["rectal_lumen"] = std::vector<int>(lumen.begin(), lumen.end());
  out.sets["outer_boundary"] = std::vector<int>(outer.begin(), outer.end());
  return out;
}

}  // namespace prostasim
