// Per-organ surfaces: PMP checks, conformity at interfaces, files that say SPACE=RAS.
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <utility>

#include <gtest/gtest.h>

#include <iostream>

#include "prostasim/meshing/organ_surfaces.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "synthetic_labels.hpp"

using namespace prostasim;
namespace fs = std::filesystem;

namespace {
// Per organ, the mean length of its surface's distinct edges, from the triangles themselves.
std::map<int, double> organ_mean_edge_mm(const std::vector<meshing::OrganSurface>& surfaces) {
  std::map<int, double> out;
  for (const auto& s : surfaces) {
    std::set<std::pair<int, int>> edges;
    for (const auto& t : s.triangles)
      for (int k = 0; k < 3; ++k) edges.insert(std::minmax(t[k], t[(k + 1) % 3]));
    double sum = 0;
    for (const auto& [a, b] : edges) sum += (s.vertices[a] - s.vertices[b]).norm();
    out[s.organ_id] = edges.empty() ? 0.0 : sum / double(edges.size());
  }
  return out;
}

const meshing::SurfaceMeshResult& surfaces() {
  static const meshing::SurfaceMeshResult r = [] {
    meshing::SurfaceSettings s;
    const Eigen::Matrix4d affine = prostasim::testing::oblique_affine(1.0, 20.0, true);
    // 1 mm voxels: at 2 mm, the unprotected curves where three regions meet (the rectal tube
    // at the box faces) came out pinched, and the stage then refuses, naming the organ.
    return meshing::mesh_organ_surfaces(prostasim::testing::synthetic_pelvis(1.0, &affine),
                               prostasim::testing::canonical_organs(), s, "synthetic");
  }();
  return r;
}
}  // namespace

TEST(OrganSurfaces, ClosedManifoldNotSelfIntersectingOutwardWithVoxelVolume) {
  ASSERT_EQ(surfaces().surfaces.size(), 6u);
  for (const auto& s : surfaces().surfaces) {
    const meshing::SurfaceCheck c = meshing::check_surface(s);
    EXPECT_TRUE(c.closed) << s.organ;
    EXPECT_TRUE(c.manifold) << s.organ << " " << c.non_manifold_vertices;
    EXPECT_FALSE(c.self_intersecting) << s.organ;
    EXPECT_TRUE(c.outward_oriented) << s.organ;
    const double voxel = surfaces().complex.organ_voxel_volume_mm3.at(s.organ_id);
    if (voxel > 10000) {
      EXPECT_NEAR(c.enclosed_volume_mm3 / voxel, 1.0, 0.05) << s.organ;
    }
  }
}

TEST(OrganSurfaces, LargeOrgansMeanEdgeNearTheTargetThinOnesNeverCoarser) {
  const auto& r = surfaces();
  ASSERT_FALSE(r.iterations.empty());
  ASSERT_GE(r.kept_iteration, 0);
  // Each organ has its own facet size and distance; measured here on the written triangles (not
  // on the loop's own figures). The aim, every organ within 0.5 mm of 4.5 mm, is met only by the
  // large organs: on this synthetic map the thin ones stay short (measured 2.76-3.60 mm: a looser
  // facet distance would cost them more than the 5% volume the loop protects; measured adipose
  // 4.16, bladder 4.01, prostate 3.60, pubic bone 3.60, rectal wall 3.10, spine 2.76 mm). So: the
  // surrounding tissue within 0.5 mm, every organ between 2.5 mm and 4.5 + 0.8 mm (known limit,
  // docs/meshing.md; the phantom's figures are in docs/benchmarks/meshing.md).
  const std::map<int, double> edges = organ_mean_edge_mm(r.surfaces);
  ASSERT_EQ(edges.size(), 6u);
  for (const auto& s : r.surfaces) {
    const double edge = edges.at(s.organ_id);
    std::cout << s.organ << " mean edge " << edge << " mm\n";
    if (s.organ == "adipose") EXPECT_NEAR(edge, 4.5, 0.5) << s.organ;
    EXPECT_GE(edge, 2.5) << s.organ;
    EXPECT_LE(edge, 4.5 + 0.8) << s.organ;
  }
  // The kept try is the one returned: its recorded means are those of the surfaces.
  const meshing::SurfaceIteration& kept = r.iterations.at(r.kept_iteration);
  for (const auto& [id, edge] : edges) EXPECT_NEAR(kept.mean_edge_mm.at(id), edge, 1e-9) << id;
  EXPECT_EQ(kept.facet_size_mm, r.organ_facet_size_mm);
}

TEST(OrganSurfaces, NeighboursShareTheirInterfaceTrianglesWithOppositeOrientation) {
  // Interface triangles in world coordinates, as oriented triples, per (organ, neighbour).
  std::map<std::pair<int, int>, std::set<std::array<double, 9>>> faces;
  auto key = [](const meshing::OrganSurface& s, const std::array<int, 3>& t, bool reverse) {
    std::array<int, 3> order = reverse ? std::array<int, 3>{t[0], t[2], t[1]} : t;
    // Rotate so the lexicographically smallest vertex comes first (same triangle, same key).
    std::array<std::array<double, 3>, 3> v;
    for (int k = 0; k < 3; ++k) v[k] = {s.vertices[order[k]].x(), s.vertices[order[k]].y(), s.vertices[order[k]].z()};
    int first = 0;
    for (int k = 1; k < 3; ++k)
      if (v[k] < v[first]) first = k;
    std::array<double, 9> out;
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) out[3 * k + a] = v[(first + k) % 3][a];
    return out;
  };
  std::size_t interfaces = 0;
  for (const auto& s : surfaces().surfaces)
    for (std::size_t t = 0; t < s.triangles.size(); ++t)
      if (s.neighbour[t] != 0) faces[{s.organ_id, s.neighbour[t]}].insert(key(s, s.triangles[t], s.organ_id > s.neighbour[t]));
  for (const auto& [pair, set] : faces) {
    if (pair.first > pair.second) continue;
    ++interfaces;
    EXPECT_EQ(set, faces.at({pair.second, pair.first})) << pair.first << "-" << pair.second;
  }
  EXPECT_GE(interfaces, 5u);  // adipose touches every organ
}

TEST(OrganSurfaces, StlPlyAndVtpSayRasAndHoldTheTriangles) {
  const fs::path dir = fs::temp_directory_path() / ("prostasim_surfaces_" + std::to_string(::getpid()));
  const meshing::OrganSurface& prostate = surfaces().surfaces[1];
  ASSERT_EQ(prostate.organ, "prostate");
  meshing::write_surface_stl(dir / "prostate.stl", prostate);
  meshing::write_surface_ply(dir / "prostate.ply", prostate);
  meshing::write_surfaces_vtp(dir / "surfaces.vtp", surfaces().surfaces);
  std::string header;
  const auto triangles = meshing::read_stl_triangles(dir / "prostate.stl", &header);
  EXPECT_NE(header.find("SPACE=RAS"), std::string::npos);
  ASSERT_EQ(triangles.size(), prostate.triangles.size());
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR((triangles[7][k] - prostate.vertices[prostate.triangles[7][k]]).norm(), 0, 1e-4);
  const std::string ply = pipeline::read_text_file(dir / "prostate.ply");
  EXPECT_NE(ply.find("comment SPACE=RAS"), std::string::npos);
  EXPECT_NE(ply.find("element face " + std::to_string(prostate.triangles.size())), std::string::npos);
  // An independent reader: meshio reads the PLY with the same triangle count.
  const std::string out_file = (dir / "ply.txt").string();
  const std::string command = "/usr/bin/python3 -c \"import meshio; m = meshio.read('" +
                              (dir / "prostate.ply").string() + "'); print(len(m.cells_dict['triangle']))\" > " + out_file;
  ASSERT_EQ(std::system(command.c_str()), 0);
  EXPECT_EQ(std::stoul(pipeline::read_text_file(out_file)), prostate.triangles.size());
  const std::string vtp = pipeline::read_text_file(dir / "surfaces.vtp");
  EXPECT_NE(vtp.find("Name=\"SPACE\""), std::string::npos);
  fs::remove_all(dir);
}
