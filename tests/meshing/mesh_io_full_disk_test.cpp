// Mesh writes on a full disk (a 16 KiB tmpfs): gmsh::write reported nothing and left a
// truncated mesh.msh under its final name. Now: an error naming the file, nothing left behind.
#include <gtest/gtest.h>

#include <string>

#include "prostasim/meshing/mesh_io.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "error_message.hpp"
#include "tiny_tmpfs.hpp"

namespace prostasim::meshing {
namespace {

// A structured block of n^3 cubes, six tetrahedra each (Kuhn split), two organs by half.
meshing::TetMesh block_mesh(int n) {
  meshing::TetMesh mesh;
  auto node = [n](int i, int j, int k) { return (k * (n + 1) + j) * (n + 1) + i; };
  for (int k = 0; k <= n; ++k)
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) mesh.nodes.emplace_back(1.1 * i, 1.2 * j, 1.3 * k);
  const int cube[8][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0},
                          {0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1}};
  const int kuhn[6][4] = {{0, 1, 3, 7}, {0, 3, 2, 7}, {0, 2, 6, 7},
                          {0, 6, 4, 7}, {0, 4, 5, 7}, {0, 5, 1, 7}};
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        for (const auto& t : kuhn) {
          std::array<int, 4> tet{};
          for (int c = 0; c < 4; ++c)
            tet[c] = node(i + cube[t[c]][0], j + cube[t[c]][1], k + cube[t[c]][2]);
          mesh.tets.push_back(tet);
          mesh.tet_organ.push_back(i < n / 2 ? 2 : 5);
        }
  mesh.organ_names = {{2, "prostate"}, {5, "bladder"}};
  return mesh;
}

using testing::internal_error_message;

TEST(MeshFullDisk, MshWriteFailsNamingTheFileAndKeepsThePreviousMesh) {
  testing::TinyTmpfs disk("msh");
  if (!disk.available()) GTEST_SKIP() << disk.why();
  const auto target = disk.path() / "mesh.msh";
  meshing::write_mesh_msh(target, block_mesh(2));  // 48 tetrahedra: fits
  const std::string message =
      internal_error_message([&] { meshing::write_mesh_msh(target, block_mesh(10)); });  // 6,000: not
  EXPECT_NE(message.find("mesh.msh"), std::string::npos) << message;
  EXPECT_NE(message.find("incomplete"), std::string::npos) << message;
  EXPECT_EQ(meshing::read_mesh_msh(target).tets.size(), 48u);
  EXPECT_EQ(disk.listing(), "mesh.msh ");
}

TEST(MeshFullDisk, VtuWriteFailsWithoutLeavingTemporaries) {
  testing::TinyTmpfs disk("vtu");
  if (!disk.available()) GTEST_SKIP() << disk.why();
  const std::string message =
      internal_error_message([&] { meshing::write_mesh_vtu(disk.path() / "mesh.vtu", block_mesh(10)); });
  EXPECT_NE(message.find("No space left on device"), std::string::npos) << message;
  EXPECT_EQ(disk.listing(), "");
}

}  // namespace
}  // namespace prostasim::meshing
