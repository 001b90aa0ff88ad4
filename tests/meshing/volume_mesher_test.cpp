// The labelled-image mesher on small in-memory label maps with known geometry.
#include <map>
#include <set>
#include <tuple>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "prostasim/meshing/mesh_quality.hpp"
#include "prostasim/meshing/node_sets.hpp"
#include "prostasim/meshing/volume_mesher.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "synthetic_labels.hpp"

using namespace prostasim;
using prostasim::testing::canonical_organs;
using prostasim::testing::oblique_affine;
using prostasim::testing::synthetic_pelvis;

namespace {

// Unoptimised, fixed cell size: fast (~0.3 s) and enough for the geometric invariants.
meshing::MeshSettings quick_settings() {
  meshing::MeshSettings s;
  s.criteria.cell_size_mm = 7.0;
  s.criteria.facet_distance_mm = 0.7;
  return s;
}

meshing::VolumeMeshResult quick_mesh(const segmentation::LabelImage& labels) {
  return meshing::mesh_label_image(labels, canonical_organs(), quick_settings(), "synthetic", false);
}

const meshing::VolumeMeshResult& plain_mesh() {
  static const meshing::VolumeMeshResult result = quick_mesh(synthetic_pelvis(2.0));
  return result;
}

std::array<int, 3> sorted(std::array<int, 3> f) {
  std::sort(f.begin(), f.end());
  return f;
}

}  // namespace

TEST(VolumeMesher, EveryBoundaryFacetCarriesThePairOfSubdomainsEitherSide) {
  const meshing::VolumeMeshResult& r = plain_mesh();
  const meshing::TetMesh& m = r.mesh;
  // Independent face -> organs map from the tetrahedra.
  std::map<std::array<int, 3>, std::vector<int>> organs_of_face;
  for (std::size_t t = 0; t < m.tets.size(); ++t)
    for (int i = 0; i < 4; ++i)
      organs_of_face[sorted({m.tets[t][(i + 1) % 4], m.tets[t][(i + 2) % 4], m.tets[t][(i + 3) % 4]})]
          .push_back(m.tet_organ[t]);
  std::set<std::array<int, 3>> expected;
  for (const auto& [face, organs] : organs_of_face) {
    ASSERT_LE(organs.size(), 2u) << "a face shared by more than two tetrahedra";
    if (organs.size() == 1 || organs[0] != organs[1]) expected.insert(face);
  }
  std::set<std::array<int, 3>> seen;
  for (const auto& f : r.facets) {
    const auto key = sorted(f.nodes);
    ASSERT_TRUE(seen.insert(key).second) << "facet listed twice";
    const auto& organs = organs_of_face.at(key);
    std::multiset<int> pair(organs.begin(), organs.end());
    if (organs.size() == 1) pair.insert(0);
    EXPECT_EQ(pair, (std::multiset<int>{f.inside_organ, f.outside_organ}));
    EXPECT_NE(f.inside_organ, 0);
    // Oriented out of the inside organ: the normal points away from that organ's tetrahedron.
    const Eigen::Vector3d& p0 = m.nodes[f.nodes[0]];
    const Eigen::Vector3d n = (m.nodes[f.nodes[1]] - p0).cross(m.nodes[f.nodes[2]] - p0);
    for (std::size_t t = 0; t < m.tets.size(); ++t) {
      if (m.tet_organ[t] != f.inside_organ) continue;
      std::set<int> tet(m.tets[t].begin(), m.tets[t].end());
      if (!tet.count(f.nodes[0]) || !tet.count(f.nodes[1]) || !tet.count(f.nodes[2])) continue;
      for (int v : m.tets[t]) {
        if (v != f.nodes[0] && v != f.nodes[1] && v != f.nodes[2]) {
          EXPECT_LT(n.dot(m.nodes[v] - p0), 0.0);
        }
      }
    }
    if (&f - r.facets.data() > 300) break;  // the orientation scan is quadratic: sample it
  }
  std::set<std::array<int, 3>> all;
  for (const auto& f : r.facets) all.insert(sorted(f.nodes));
  EXPECT_EQ(all, expected);
  // CGAL's own surface patch indices agree on nearly every facet.
  EXPECT_LT(double(r.patch_mismatches), 0.01 * double(r.facets.size()));
}

TEST(VolumeMesher, EveryOrganMeshedNoInvertedElementAndVolumesMatchVoxels) {
  const meshing::VolumeMeshResult& r = plain_mesh();
  const meshing::MeshQuality q = meshing::compute_mesh_quality(r.mesh, r.facets, r.organ_voxel_volume_mm3);
  EXPECT_EQ(q.inverted, 0);
  ASSERT_EQ(q.organs.size(), 6u);
  for (const auto& organ : q.organs) {
    EXPECT_GT(organ.tets, 0) << organ.name;
    // 3.5% on this coarse 2 mm map (the voxel staircase of a 14 cm^3 sphere); the 3% must-hold
    // is asserted on the default 1 mm phantom in tests/stages/mesh_phantom.sh.
    if (organ.voxel_volume_mm3 > 10000) {
      EXPECT_LT(std::abs(organ.volume_error), 0.035) << organ.name << " " << organ.volume_mm3;
    }
  }
  double total = 0, voxels = 0;
  for (const auto& organ : q.organs) total += organ.volume_mm3, voxels += organ.voxel_volume_mm3;
  EXPECT_NEAR(total / voxels, 1.0, 0.01);
}

TEST(VolumeMesher, SameSeedSameMeshOtherSeedOtherMesh) {
  const meshing::VolumeMeshResult again = quick_mesh(synthetic_pelvis(2.0));
  const meshing::VolumeMeshResult& first = plain_mesh();
  ASSERT_EQ(again.mesh.nodes.size(), first.mesh.nodes.size());
  EXPECT_EQ(again.mesh.tets, first.mesh.tets);
  EXPECT_EQ(again.mesh.tet_organ, first.mesh.tet_organ);
  for (std::size_t n = 0; n < first.mesh.nodes.size(); ++n)
    ASSERT_EQ(again.mesh.nodes[n], first.mesh.nodes[n]);
  meshing::MeshSettings other = quick_settings();
  other.seed = 99;
  const meshing::VolumeMeshResult different =
      meshing::mesh_label_image(synthetic_pelvis(2.0), canonical_organs(), other, "synthetic", false);
  EXPECT_NE(different.mesh.tets, first.mesh.tets);
}

TEST(VolumeMesher, OptimisedMeshIsTheSameTwice) {
  // The optimisers are bounded by counts (rounds, perturbation attempts), never by time: the
  // same input and seed give the same optimised mesh however busy the machine is.
  meshing::MeshSettings s;
  s.criteria.target_tet_count = 6000;
  const meshing::VolumeMeshResult a = meshing::mesh_label_image(synthetic_pelvis(4.0), canonical_organs(), s, "synthetic");
  const meshing::VolumeMeshResult b = meshing::mesh_label_image(synthetic_pelvis(4.0), canonical_organs(), s, "synthetic");
  ASSERT_FALSE(a.optimisation_rounds.empty());
  EXPECT_GT(a.optimisation_rounds.front().perturb_attempts, 0);
  EXPECT_EQ(a.mesh.tets, b.mesh.tets);
  ASSERT_EQ(a.mesh.nodes.size(), b.mesh.nodes.size());
  for (std::size_t n = 0; n < a.mesh.nodes.size(); ++n) ASSERT_EQ(a.mesh.nodes[n], b.mesh.nodes[n]);
  // The sliver list agrees with the mesh: present exactly when an angle is below the minimum.
  const meshing::MeshQuality q = meshing::compute_mesh_quality(a.mesh, a.facets, a.organ_voxel_volume_mm3);
  EXPECT_EQ(q.min_dihedral_deg < s.optimisation.min_dihedral_deg, !a.slivers.empty());
}

// A mirrored (negative determinant) and an oblique affine: the same voxel array meshes to the
// same mesh in the scaled voxel frame, so the world nodes must be the plain ones mapped by
// A_new * A_plain^-1, every tetrahedron positively oriented, volumes unchanged.
class AffineCase : public ::testing::TestWithParam<std::pair<double, bool>> {};

TEST_P(AffineCase, NodesFollowTheAffineAndTetsStayPositive) {
  const auto [degrees, mirror] = GetParam();
  const Eigen::Matrix4d affine = oblique_affine(2.0, degrees, mirror);
  const segmentation::LabelImage labels = synthetic_pelvis(2.0, &affine);
  const meshing::VolumeMeshResult r = quick_mesh(labels);
  const meshing::VolumeMeshResult& plain = plain_mesh();
  ASSERT_EQ(r.mesh.nodes.size(), plain.mesh.nodes.size());
  const Eigen::Matrix4d plain_to_new = affine * synthetic_pelvis(2.0).geometry.voxel_to_world.inverse();
  double worst = 0;
  for (std::size_t n = 0; n < r.mesh.nodes.size(); ++n)
    worst = std::max(worst, ((plain_to_new * plain.mesh.nodes[n].homogeneous()).head<3>() -
                             r.mesh.nodes[n]).norm());
  EXPECT_LT(worst, 1e-9);
  const meshing::MeshQuality q = meshing::compute_mesh_quality(r.mesh, r.facets, r.organ_voxel_volume_mm3);
  const meshing::MeshQuality qp = meshing::compute_mesh_quality(plain.mesh, plain.facets, plain.organ_voxel_volume_mm3);
  EXPECT_EQ(q.inverted, 0);
  for (std::size_t t = 0; t < r.mesh.tets.size(); ++t) {
    const auto& tet = r.mesh.tets[t];
    ASSERT_GT(meshing::signed_tet_volume(r.mesh.nodes[tet[0]], r.mesh.nodes[tet[1]], r.mesh.nodes[tet[2]],
                                r.mesh.nodes[tet[3]]), 0.0);
  }
  for (std::size_t o = 0; o < q.organs.size(); ++o)
    EXPECT_NEAR(q.organs[o].volume_mm3, qp.organs[o].volume_mm3, 1e-6 * qp.organs[o].volume_mm3);
  // Facets stay oriented out of their inside organ: the enclosed volume of each organ's closed
  // surface (divergence theorem) is positive and equals its tetrahedra's volume.
  std::map<int, double> enclosed;
  for (const auto& f : r.facets) {
    const auto& p0 = r.mesh.nodes[f.nodes[0]];
    const auto& p1 = r.mesh.nodes[f.nodes[1]];
    const auto& p2 = r.mesh.nodes[f.nodes[2]];
    const double v = p0.dot(p1.cross(p2)) / 6.0;
    enclosed[f.inside_organ] += v;
    if (f.outside_organ != 0) enclosed[f.outside_organ] -= v;
  }
  for (const auto& organ : q.organs)
    EXPECT_NEAR(enclosed[organ.id], organ.volume_mm3, 1e-6 * organ.volume_mm3) << organ.name;
}

INSTANTIATE_TEST_SUITE_P(Handedness, AffineCase,
                         ::testing::Values(std::make_pair(0.0, true), std::make_pair(27.0, false),
                                           std::make_pair(27.0, true)));

TEST(VolumeMesher, NodeSetsFindBonesLumenAndOuterBoundary) {
  const meshing::VolumeMeshResult& r = plain_mesh();
  const meshing::NodeSets sets = meshing::build_node_sets(r.mesh, r.facets, canonical_organs());
  ASSERT_TRUE(sets.sets.count("rigid:pubic_bone"));
  ASSERT_TRUE(sets.sets.count("rigid:spine"));
  const auto& lumen = sets.sets.at("rectal_lumen");
  const auto& outer = sets.sets.at("outer_boundary");
  ASSERT_GT(lumen.size(), 20u);
  ASSERT_GT(outer.size(), 100u);
  // Box faces lie half a voxel outside the voxel centres: x in [-1, 99], y in [-1, 95], z in [-1, 79].
  auto to_face = [](const Eigen::Vector3d& p) {
    return std::min({std::abs(p.x() + 1), std::abs(99 - p.x()), std::abs(p.y() + 1),
                     std::abs(95 - p.y()), std::abs(p.z() + 1), std::abs(79 - p.z())});
  };
  // The lumen is the tube of radius 7 mm around (x, y) = (49, 69) mm; at its rims it meets the
  // box faces.
  for (int n : lumen) {
    const auto& p = r.mesh.nodes[n];
    EXPECT_TRUE(std::abs(std::hypot(p.x() - 49, p.y() - 69) - 7.0) < 1.6 || to_face(p) < 2.5)
        << p.transpose();
  }
  // Outer boundary nodes lie on the box faces or on the lumen's rims; none is deep inside.
  std::size_t on_faces = 0;
  for (int n : outer) {
    const auto& p = r.mesh.nodes[n];
    const bool rim = std::abs(std::hypot(p.x() - 49, p.y() - 69) - 7.0) < 1.6 &&
                     std::min(std::abs(p.z() + 1), std::abs(79 - p.z())) < 4.0;
    EXPECT_TRUE(to_face(p) < 2.0 || rim) << p.transpose();  // one voxel: junction curves
    on_faces += to_face(p) < 1.0;
  }
  EXPECT_GT(on_faces, outer.size() * 9 / 10);
  for (int n : sets.sets.at("rigid:pubic_bone")) {
    const auto& p = r.mesh.nodes[n];
    EXPECT_TRUE(p.y() < 20 && p.y() > 1) << p.transpose();
  }
}

TEST(VolumeMesher, ReachesTheTargetCountWithOptimisationAndNoSliversBelowTenDegrees) {
  meshing::MeshSettings s;
  s.criteria.thin_organ_distance_factor = 0;  // fewer surface facets: a small, fast target
  s.criteria.target_tet_count = 24000;
  const meshing::VolumeMeshResult r = meshing::mesh_label_image(synthetic_pelvis(2.0), canonical_organs(), s, "synthetic");
  EXPECT_NEAR(double(r.mesh.tet_count()), 24000.0, 2400.0);
  const meshing::MeshQuality q = meshing::compute_mesh_quality(r.mesh, r.facets, r.organ_voxel_volume_mm3);
  EXPECT_EQ(q.inverted, 0);
  EXPECT_GT(q.min_dihedral_deg, 8.0);
  EXPECT_LT(q.tets_below_10_deg, q.tets / 200);
}

TEST(VolumeMesherBadInput, EmptyLabelMapIsAnInputError) {
  segmentation::LabelImage labels = synthetic_pelvis(4.0);
  std::fill(labels.voxels.begin(), labels.voxels.end(), 0);
  try {
    quick_mesh(labels);
    FAIL();
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("empty"), std::string::npos) << e.what();
  }
}

TEST(VolumeMesherBadInput, OrganOfTheTableWithoutVoxelsIsNamed) {
  segmentation::LabelImage labels = synthetic_pelvis(2.0);
  for (auto& v : labels.voxels)
    if (v == 3) v = 1;
  try {
    quick_mesh(labels);
    FAIL();
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bladder"), std::string::npos) << e.what();
  }
}

TEST(VolumeMesherBadInput, OrganTooSmallForTheSizesIsNamed) {
  segmentation::LabelImage labels = synthetic_pelvis(2.0);
  for (auto& v : labels.voxels)
    if (v == 5) v = 1;
  labels.at(10, 40, 30) = 5;  // one 2 mm voxel of pubic bone against facet size 4.5 mm
  meshing::MeshSettings s = quick_settings();
  s.criteria.facet_distance_mm = 1.0;
  try {
    meshing::mesh_label_image(labels, canonical_organs(), s, "synthetic", false);
    FAIL();
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("pubic_bone"), std::string::npos) << e.what();
  }
}

TEST(VolumeMesherBadInput, LabelNotInTheTableIsNamed) {
  segmentation::LabelImage labels = synthetic_pelvis(4.0);
  labels.at(3, 3, 3) = 17;
  try {
    quick_mesh(labels);
    FAIL();
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("label 17"), std::string::npos) << e.what();
  }
}

TEST(VolumeMesherBadInput, SizesLargerThanTheDomainNameTheSetting) {
  meshing::MeshSettings s = quick_settings();
  s.criteria.facet_size_mm = 500;
  try {
    meshing::mesh_label_image(synthetic_pelvis(4.0), canonical_organs(), s, "synthetic", false);
    FAIL();
  } catch (const pipeline::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("facet_size_mm"), std::string::npos) << e.what();
  }
  s = quick_settings();
  s.criteria.cell_size_mm = 400;
  EXPECT_THROW(meshing::mesh_label_image(synthetic_pelvis(4.0), canonical_organs(), s, "synthetic", false),
               pipeline::UsageError);
  s = quick_settings();
  s.criteria.facet_angle_deg = 40;
  EXPECT_THROW(meshing::mesh_label_image(synthetic_pelvis(4.0), canonical_organs(), s, "synthetic", false),
               pipeline::UsageError);
}

TEST(VolumeMesherBadInput, FinalPassSettingsOutOfRangeNameTheSetting) {
  for (const auto& [passes, tries, name] : {std::tuple{11, 200, "final_passes"}, std::tuple{-1, 200, "final_passes"},
                                            std::tuple{3, 1001, "final_pass_random_tries"}}) {
    meshing::MeshSettings s = quick_settings();
    s.optimisation.final_passes = passes;
    s.optimisation.final_pass_random_tries = tries;
    try {
      validate(s);
      FAIL() << name;
    } catch (const pipeline::UsageError& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  }
  for (const int refinements : {-1, 11}) {
    meshing::MeshSettings s = quick_settings();
    s.optimisation.sliver_refinements = refinements;
    try {
      validate(s);
      FAIL() << "sliver_refinements " << refinements;
    } catch (const pipeline::UsageError& e) {
      EXPECT_NE(std::string(e.what()).find("sliver_refinements"), std::string::npos) << e.what();
    }
  }
  meshing::MeshSettings ok = quick_settings();
  ok.optimisation.final_passes = 0;  // off is allowed
  ok.optimisation.sliver_refinements = 0;
  EXPECT_NO_THROW(validate(ok));
}

TEST(VolumeMesherBadInput, UnreachableTargetCountWithChosenFacetsIsTheInputsFault) {
  // Facet criteria chosen from the input: even coarsened as far as its thinnest organ allows
  // (3x at least) this map needs far more than 500
  // tetrahedra, so the map is too detailed for the count (exit 3), and the message says why in
  // the input's terms and names the settings with their pipeline.toml keys.
  meshing::MeshSettings s;
  s.criteria.target_tet_count = 500;
  try {
    meshing::mesh_label_image(synthetic_pelvis(2.0), canonical_organs(), s, "synthetic", false);
    FAIL();
  } catch (const pipeline::InputError& e) {
    const std::string m = e.what();
    for (const char* word : {"target_tet_count 500", "thinnest organ", "voxels 2.00 x 2.00 x 2.00 mm",
                             "--target-tets (pipeline.toml [stages.mesh.parameters] target_tets)",
                             "facet_distance_mm"})
      EXPECT_NE(m.find(word), std::string::npos) << word << " in " << m;
  }
}

TEST(VolumeMesherBadInput, UnreachableTargetCountWithGivenFacetsNamesTheSetting) {
  // The user's own facet criteria: a setting to change (usage, exit 2).
  meshing::MeshSettings s;
  s.criteria.target_tet_count = 500;
  s.criteria.facet_size_mm = 4.5;
  s.criteria.facet_distance_mm = 1.0;
  try {
    meshing::mesh_label_image(synthetic_pelvis(2.0), canonical_organs(), s, "synthetic", false);
    FAIL();
  } catch (const pipeline::UsageError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("target_tet_count"), std::string::npos) << m;
    EXPECT_NE(m.find("pipeline.toml [stages.mesh.parameters] facet_size_mm"), std::string::npos) << m;
  }
}

TEST(VolumeMesher, FacetCriteriaFollowTheVoxelSize) {
  // 4 mm voxels: the facet distance starts at half a voxel (2 mm), not 1 mm, so the surface does
  // not follow the voxel staircase; the facet size stays the study's 4.5 mm when the count allows.
  meshing::MeshSettings s;
  s.criteria.target_tet_count = 6000;
  const meshing::VolumeMeshResult r =
      meshing::mesh_label_image(synthetic_pelvis(4.0), canonical_organs(), s, "synthetic", false);
  EXPECT_GE(r.facet_distance_mm_used, 2.0 - 1e-12);
  EXPECT_GE(r.facet_size_mm_used, 4.5 - 1e-12);
  EXPECT_NEAR(double(r.mesh.tet_count()), 6000, 600);
  ASSERT_FALSE(r.trials.empty());
  EXPECT_EQ(r.trials.front().cell_size_mm, 0.0);  // the facet criteria alone come first
}
