#include "prostasim/meshing/mesh_pieces.hpp"

#include <algorithm>
#include <array>
#include <map>
#include <numeric>
#include <set>
#include <utility>

#include <Eigen/Dense>
#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::meshing {
namespace {

int find_root(std::vector<int>& parent, int t) {
  while (parent[t] != t) t = parent[t] = parent[parent[t]];
  return t;
}

}  // namespace

std::vector<MeshPiece> mesh_pieces(const TetMesh& mesh) {
  const int n = static_cast<int>(mesh.tets.size());
  // Every face as its sorted node triple with its tetrahedron; equal neighbours share a face.
  std::vector<std::pair<std::array<int, 3>, int>> faces;
  faces.reserve(4 * mesh.tets.size());
  for (int t = 0; t < n; ++t)
    for (int skip = 0; skip < 4; ++skip) {
      std::array<int, 3> f{};
      for (int c = 0, m = 0; c < 4; ++c)
        if (c != skip) f[m++] = mesh.tets[t][c];
      std::sort(f.begin(), f.end());
      faces.emplace_back(f, t);
    }
  std::sort(faces.begin(), faces.end());
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  for (std::size_t i = 1; i < faces.size(); ++i)
    if (faces[i].first == faces[i - 1].first) {
      const int a = find_root(parent, faces[i].second), b = find_root(parent, faces[i - 1].second);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  std::map<int, MeshPiece> by_root;  // root = lowest tetrahedron index of the piece
  std::map<int, std::set<std::string>> organs;
  for (int t = 0; t < n; ++t) {
    MeshPiece& piece = by_root[find_root(parent, t)];
    const auto& tet = mesh.tets[t];
    const Eigen::Vector3d& p0 = mesh.nodes[tet[0]];
    Eigen::Matrix3d edges;
    edges << mesh.nodes[tet[1]] - p0, mesh.nodes[tet[2]] - p0, mesh.nodes[tet[3]] - p0;
    const double volume = std::abs(edges.determinant()) / 6.0;
    const Eigen::Vector3d centre =
        (p0 + mesh.nodes[tet[1]] + mesh.nodes[tet[2]] + mesh.nodes[tet[3]]) / 4.0;
    ++piece.tets;
    piece.volume_mm3 += volume;
    piece.centroid_mm += volume * centre;
    const int organ = t < static_cast<int>(mesh.tet_organ.size()) ? mesh.tet_organ[t] : 0;
    const auto name = mesh.organ_names.find(organ);
    organs[find_root(parent, t)].insert(name != mesh.organ_names.end() ? name->second
                                                                       : std::to_string(organ));
  }
  std::vector<MeshPiece> pieces;
  for (auto& [root, piece] : by_root) {
    if (piece.volume_mm3 > 0) piece.centroid_mm /= piece.volume_mm3;
    piece.organs.assign(organs[root].begin(), organs[root].end());
    pieces.push_back(std::move(piece));
  }
  std::stable_sort(pieces.begin(), pieces.end(),
                   [](const MeshPiece& a, const MeshPiece& b) { return a.tets > b.tets; });
  return pieces;
}

void require_one_piece(const TetMesh& mesh, const std::string& source) {
  const std::vector<MeshPiece> pieces = mesh_pieces(mesh);
  if (pieces.size() <= 1) return;
  std::string list;
  const std::size_t shown = std::min<std::size_t>(pieces.size(), 10);
  for (std::size_t i = 0; i < shown; ++i) {
    const MeshPiece& p = pieces[i];
    std::string organs;
    for (const std::string& name : p.organs) organs += (organs.empty() ? "" : "+") + name;
    list += fmt::format("{}{} tetrahedra ({}) at ({:.1f}, {:.1f}, {:.1f}) mm", i ? "; " : "",
                        p.tets, organs, p.centroid_mm.x(), p.centroid_mm.y(), p.centroid_mm.z());
  }
  if (shown < pieces.size()) list += fmt::format("; and {} more", pieces.size() - shown);
  throw pipeline::InputError(fmt::format(
      "{}: the mesh has {} separate pieces (tetrahedra joined by shared faces), largest first: {}. "
      "Nothing holds the smaller pieces, so no simulation can run on it. Change the segmentation "
      "so the labelled tissue is one body: remove the detached pieces from the label map, or join "
      "them to the body (prostasim-segment removes pieces not face-connected to it; a piece "
      "joined to it by a thin bridge of voxels can still mesh apart)",
      source, pieces.size(), list));
}

}  // namespace prostasim::meshing
