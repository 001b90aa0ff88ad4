// The face-connected pieces of a mesh, and the refusal of a mesh in several pieces, on box meshes
// with known tetrahedra counts and centroids.
#include <gtest/gtest.h>

#include <string>

#include "prostasim/meshing/box_mesh.hpp"
#include "prostasim/meshing/mesh_pieces.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::meshing {
namespace {

// `b` appended to `a`; b's nodes within 1e-9 mm of one of a's are merged into it.
TetMesh joined(const TetMesh& a, const TetMesh& b) {
  TetMesh out = a;
  std::vector<int> index_of(b.nodes.size());
  for (std::size_t i = 0; i < b.nodes.size(); ++i) {
    index_of[i] = -1;
    for (std::size_t j = 0; j < a.nodes.size(); ++j)
      if ((a.nodes[j] - b.nodes[i]).norm() < 1e-9) index_of[i] = static_cast<int>(j);
    if (index_of[i] < 0) {
      index_of[i] = static_cast<int>(out.nodes.size());
      out.nodes.push_back(b.nodes[i]);
    }
  }
  for (std::size_t t = 0; t < b.tets.size(); ++t) {
    out.tets.push_back({index_of[b.tets[t][0]], index_of[b.tets[t][1]], index_of[b.tets[t][2]],
                        index_of[b.tets[t][3]]});
    out.tet_organ.push_back(b.tet_organ[t]);
  }
  out.organ_names.insert(b.organ_names.begin(), b.organ_names.end());
  return out;
}

TetMesh box(const Eigen::Vector3d& origin, double size, int cells, int organ_id, const char* name) {
  BoxMeshOptions o;
  o.origin_mm = origin;
  o.size_mm = Eigen::Vector3d::Constant(size);
  o.nx = o.ny = o.nz = cells;
  o.organ_id = organ_id;
  o.organ_name = name;
  return make_box_tet_mesh(o);
}

TEST(MeshPieces, OneBoxIsOnePieceAndPasses) {
  const TetMesh mesh = box(Eigen::Vector3d::Zero(), 10.0, 3, 1, "adipose");
  const std::vector<MeshPiece> pieces = mesh_pieces(mesh);
  ASSERT_EQ(pieces.size(), 1u);
  EXPECT_EQ(pieces[0].tets, 6 * 27);
  EXPECT_NEAR(pieces[0].volume_mm3, 1000.0, 1e-9);
  EXPECT_LT((pieces[0].centroid_mm - Eigen::Vector3d(5, 5, 5)).norm(), 1e-9);
  EXPECT_NO_THROW(require_one_piece(mesh, "one.msh"));
}

TEST(MeshPieces, TwoBoxesAreTwoPiecesAndAreRefusedNamingThem) {
  // A floating box 20 mm away, and one sharing only a corner node with the body: no shared face,
  // so a piece of its own (nodes in common do not hold it).
  const TetMesh body = box(Eigen::Vector3d::Zero(), 10.0, 2, 1, "adipose");
  const TetMesh floating = box(Eigen::Vector3d(30, 0, 0), 2.0, 1, 1, "adipose");
  const TetMesh corner = box(Eigen::Vector3d(10, 10, 10), 4.0, 1, 6, "spine");
  const TetMesh mesh = joined(joined(body, floating), corner);
  ASSERT_EQ(mesh.nodes.size(), body.nodes.size() + 8 + 7);  // the corner node is shared
  const std::vector<MeshPiece> pieces = mesh_pieces(mesh);
  ASSERT_EQ(pieces.size(), 3u);
  EXPECT_EQ(pieces[0].tets, 48);
  EXPECT_EQ(pieces[1].tets, 6);
  EXPECT_EQ(pieces[2].tets, 6);
  EXPECT_LT((pieces[0].centroid_mm - Eigen::Vector3d(5, 5, 5)).norm(), 1e-9);
  // Equal counts: the piece met first in the mesh first.
  EXPECT_LT((pieces[1].centroid_mm - Eigen::Vector3d(31, 1, 1)).norm(), 1e-9);
  EXPECT_LT((pieces[2].centroid_mm - Eigen::Vector3d(12, 12, 12)).norm(), 1e-9);
  EXPECT_EQ(pieces[2].organs, (std::vector<std::string>{"spine"}));
  try {
    require_one_piece(mesh, "case/mesh/mesh.msh");
    FAIL() << "a mesh in 3 pieces must be refused";
  } catch (const pipeline::InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("case/mesh/mesh.msh"), std::string::npos) << what;
    EXPECT_NE(what.find("3 separate pieces"), std::string::npos) << what;
    EXPECT_NE(what.find("48 tetrahedra (adipose) at (5.0, 5.0, 5.0) mm"), std::string::npos) << what;
    EXPECT_NE(what.find("6 tetrahedra (adipose) at (31.0, 1.0, 1.0) mm"), std::string::npos) << what;
    EXPECT_NE(what.find("6 tetrahedra (spine) at (12.0, 12.0, 12.0) mm"), std::string::npos) << what;
    EXPECT_NE(what.find("segmentation"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace prostasim::meshing
