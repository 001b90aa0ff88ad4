#include "prostasim/meshing/box_mesh.hpp"

#include <random>

#include <Eigen/LU>
#include <utility>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::meshing {
namespace {

double signed_volume6(const TetMesh& mesh, const std::array<int, 4>& t) {
  const Eigen::Vector3d& x0 = mesh.nodes[t[0]];
  Eigen::Matrix3d D;
  D << mesh.nodes[t[1]] - x0, mesh.nodes[t[2]] - x0, mesh.nodes[t[3]] - x0;
  return D.determinant();
}

}  // namespace

TetMesh make_box_tet_mesh(const BoxMeshOptions& o) {
  PROSTASIM_CHECK(o.nx > 0 && o.ny > 0 && o.nz > 0, pipeline::UsageError, "box mesh needs >= 1 cell per axis");
  TetMesh mesh;
  const int px = o.nx + 1, py = o.ny + 1, pz = o.nz + 1;
  const Eigen::Vector3d h(o.size_mm.x() / o.nx, o.size_mm.y() / o.ny, o.size_mm.z() / o.nz);
  std::mt19937_64 random(o.seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  mesh.nodes.reserve(static_cast<std::size_t>(px) * py * pz);
  for (int k = 0; k < pz; ++k)
    for (int j = 0; j < py; ++j)
      for (int i = 0; i < px; ++i) {
        Eigen::Vector3d x = o.origin_mm + Eigen::Vector3d(i * h.x(), j * h.y(), k * h.z());
        const bool interior = i > 0 && j > 0 && k > 0 && i < o.nx && j < o.ny && k < o.nz;
        if (interior && o.jitter > 0.0)
          for (int a = 0; a < 3; ++a) x[a] += o.jitter * h[a] * uniform(random);
        mesh.nodes.push_back(x);
      }
  auto node = [&](int i, int j, int k) { return i + px * (j + py * k); };
  // Cube corner c has offsets (c & 1, (c >> 1) & 1, (c >> 2) & 1).
  static const int kuhn[6][4] = {{0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7},
                                 {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7}};
  static const int five_even[5][4] = {{0, 3, 5, 6}, {1, 0, 3, 5}, {2, 0, 3, 6},
                                      {4, 0, 5, 6}, {7, 3, 5, 6}};
  static const int five_odd[5][4] = {{1, 2, 4, 7}, {0, 1, 2, 4}, {3, 1, 2, 7},
                                     {5, 1, 4, 7}, {6, 2, 4, 7}};
  for (int k = 0; k < o.nz; ++k)
    for (int j = 0; j < o.ny; ++j)
      for (int i = 0; i < o.nx; ++i) {
        int corner[8];
        for (int c = 0; c < 8; ++c) corner[c] = node(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
        const int (*pattern)[4] = kuhn;
        int count = 6;
        if (o.split == HexSplit::five) {
          pattern = ((i + j + k) % 2 == 0) ? five_even : five_odd;
          count = 5;
        }
        for (int t = 0; t < count; ++t) {
          std::array<int, 4> tet{corner[pattern[t][0]], corner[pattern[t][1]],
                                 corner[pattern[t][2]], corner[pattern[t][3]]};
          if (signed_volume6(mesh, tet) < 0.0) std::swap(tet[2], tet[3]);
          PROSTASIM_CHECK(signed_volume6(mesh, tet) > 0.0, pipeline::UsageError,
                          "box mesh jitter too large: inverted tetrahedron");
          mesh.tets.push_back(tet);
        }
      }
  mesh.tet_organ.assign(mesh.tets.size(), o.organ_id);
  mesh.organ_names[o.organ_id] = o.organ_name;
  return mesh;
}

void tag_tets_by_centroid(TetMesh& mesh, const std::function<int(const Eigen::Vector3d&)>& organ_of,
                          const std::map<int, std::string>& organ_names) {
  mesh.tet_organ.resize(mesh.tets.size());
  for (std::size_t t = 0; t < mesh.tets.size(); ++t) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int n : mesh.tets[t]) c += mesh.nodes[n];
    mesh.tet_organ[t] = organ_of(c / 4.0);
  }
  mesh.organ_names = organ_names;
}

}  // namespace prostasim::meshing
