#include <map>
#include <set>

#include <Eigen/Geometry>
#include <fmt/format.h>
#include <gmsh.h>

#include "gmsh_session.hpp"
#include "prostasim/meshing/peer_mesher.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/stage.hpp"

namespace prostasim::meshing {

PeerMeshResult mesh_surfaces_with_gmsh(const TetMesh& complex_nodes,
                                       const std::vector<LabelledFacet>& facets,
                                       double mesh_size_max_mm, bool optimise) {
  PeerMeshResult out;
  detail::GmshSession session;
  gmsh::model::add("peer");
  // Surface patches: one per unordered organ pair.
  std::map<std::pair<int, int>, std::vector<const LabelledFacet*>> patches;
  for (const auto& f : facets)
    patches[{std::min(f.inside_organ, f.outside_organ), std::max(f.inside_organ, f.outside_organ)}]
        .push_back(&f);
  std::map<int, std::vector<int>> boundary_of_organ;
  std::set<int> placed;
  int tag = 0;
  std::size_t next_element = 1;
  for (const auto& [pair, list] : patches) {
    ++tag;
    gmsh::model::addDiscreteEntity(2, tag);
    std::vector<std::size_t> node_tags, triangle_nodes, triangle_tags;
    std::vector<double> coords;
    for (const auto* f : list)
      for (int v : f->nodes)
        if (placed.insert(v).second) {
          node_tags.push_back(std::size_t(v) + 1);
          for (int a = 0; a < 3; ++a) coords.push_back(complex_nodes.nodes[v][a]);
        }
    if (!node_tags.empty()) gmsh::model::mesh::addNodes(2, tag, node_tags, coords);
    for (const auto* f : list) {
      triangle_tags.push_back(next_element++);
      for (int v : f->nodes) triangle_nodes.push_back(std::size_t(v) + 1);
    }
    gmsh::model::mesh::addElementsByType(tag, 2, triangle_tags, triangle_nodes);
    for (int organ : {pair.first, pair.second})
      if (organ != 0) boundary_of_organ[organ].push_back(tag);
  }
  // Volumes through the built-in kernel: surface loops of the discrete (already meshed) surfaces,
  // which gmsh keeps as they are, as in its tutorial t13.
  for (const auto& [organ, surfaces] : boundary_of_organ) {
    const int loop = gmsh::model::geo::addSurfaceLoop(surfaces);
    gmsh::model::geo::addVolume({loop}, organ);
  }
  gmsh::model::geo::synchronize();
  gmsh::option::setNumber("Mesh.MeshSizeMax", mesh_size_max_mm);
  // Interior sizes from MeshSizeMax alone (not interpolated from the boundary triangles), so the
  // element count can be matched to ours.
  gmsh::option::setNumber("Mesh.MeshSizeExtendFromBoundary", 0);
  gmsh::option::setNumber("Mesh.MeshSizeFromPoints", 0);
  gmsh::option::setNumber("Mesh.Optimize", optimise ? 1 : 0);
  gmsh::option::setNumber("Mesh.Algorithm3D", 1);  // Delaunay
  pipeline::Stopwatch watch;
  gmsh::model::mesh::generate(3);
  out.seconds = watch.seconds();

  std::vector<std::size_t> node_tags;
  std::vector<double> coords, parametric;
  gmsh::model::mesh::getNodes(node_tags, coords, parametric, -1, -1, false, false);
  std::map<std::size_t, int> index_of;
  for (std::size_t i = 0; i < node_tags.size(); ++i) {
    index_of[node_tags[i]] = static_cast<int>(out.mesh.nodes.size());
    out.mesh.nodes.emplace_back(coords[3 * i], coords[3 * i + 1], coords[3 * i + 2]);
  }
  for (const auto& [organ, surfaces] : boundary_of_organ) {
    std::vector<std::size_t> element_tags, element_nodes;
    gmsh::model::mesh::getElementsByType(4, element_tags, element_nodes, organ);
    for (std::size_t e = 0; e < element_tags.size(); ++e) {
      std::array<int, 4> tet{};
      for (int k = 0; k < 4; ++k) tet[k] = index_of.at(element_nodes[4 * e + k]);
      const auto& n = out.mesh.nodes;
      if ((n[tet[1]] - n[tet[0]]).dot((n[tet[2]] - n[tet[0]]).cross(n[tet[3]] - n[tet[0]])) < 0) {
        std::swap(tet[1], tet[2]);
        ++out.reoriented;
      }
      out.mesh.tets.push_back(tet);
      out.mesh.tet_organ.push_back(organ);
    }
  }
  out.mesh.organ_names = complex_nodes.organ_names;
  return out;
}

}  // namespace prostasim::meshing
