// A model's organs from the tables: soft organs take the table's material or the shear-wave
// modulus, rigid ones are fixed, unknown organs and missing materials are input errors; a model
// without bones holds the anterior quarter of its outer boundary.
#include <gtest/gtest.h>

#include "prostasim/fem/model_organs.hpp"
#include "prostasim/meshing/box_mesh.hpp"
#include "prostasim/pipeline/errors.hpp"

#include "fem_test_meshes.hpp"

using namespace prostasim;
using namespace prostasim::fem;

namespace {
// A 10 x 20 x 10 mm box, organ 1 for y < 10 and organ 2 above.
meshing::TetMesh two_organ_box() {
  meshing::BoxMeshOptions o;
  o.size_mm = {10.0, 20.0, 10.0};
  o.nx = 2;
  o.ny = 4;
  o.nz = 2;
  meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
  meshing::tag_tets_by_centroid(mesh, [](const Eigen::Vector3d& c) { return c.y() < 10.0 ? 1 : 2; },
                       {{1, "prostate"}, {2, "pubic_bone"}});
  return mesh;
}

segmentation::OrganTable organs(segmentation::OrganKind second) {
  segmentation::OrganTable table;
  table.add({1, "prostate", segmentation::OrganKind::soft});
  table.add({2, "pubic_bone", second});
  return table;
}
}  // namespace

TEST(ModelOrgans, SoftOrgansTakeTheirMaterialAndRigidOnesAreFixed) {
  const meshing::TetMesh mesh = two_organ_box();
  meshing::NodeSets sets;
  sets.sets["rigid:pubic_bone"] = {0};
  Model model;
  const std::map<std::string, Material> table = {{"prostate", prostasim::testing::make_material(60.0, 0.49)}};
  add_organ_models(model, mesh, sets, organs(segmentation::OrganKind::rigid), table, {}, {"m.msh", "o.csv", "t.csv", ""});
  ASSERT_EQ(model.organs.size(), 2u);
  EXPECT_FALSE(model.organs[0].rigid);
  EXPECT_DOUBLE_EQ(model.organs[0].material.young_modulus_kpa, 60.0);
  EXPECT_TRUE(model.organs[1].rigid);
  EXPECT_EQ(model.fixed.rigid_organs, std::vector<std::string>{"pubic_bone"});
  EXPECT_EQ(model.fixed.node_sets, std::vector<std::string>{"rigid:pubic_bone"});
}

TEST(ModelOrgans, ShearWaveSpeedGivesTheModulusAndMissingEntriesAreInputErrors) {
  const meshing::TetMesh mesh = two_organ_box();
  Model model;
  const std::map<std::string, Material> table = {{"prostate", prostasim::testing::make_material(60.0, 0.49)},
                                                 {"pubic_bone", prostasim::testing::make_material(1e4, 0.3)}};
  add_organ_models(model, mesh, {}, organs(segmentation::OrganKind::soft), table, {{"prostate", 2.0}},
                   {"m.msh", "o.csv", "t.csv", "s.csv"});
  // E = 2 rho c^2 (1 + nu): rho 1000 kg/m^3, c 2 m/s, nu 0.49 -> 11.92 kPa.
  EXPECT_NEAR(model.organs[0].material.young_modulus_kpa, 2.0 * 1000.0 * 4.0 * 1.49 / 1000.0, 1e-12);
  Model missing;
  EXPECT_THROW(add_organ_models(missing, mesh, {}, organs(segmentation::OrganKind::soft), {}, {}, {"m.msh", "o.csv", "t.csv", ""}),
               pipeline::InputError);
  segmentation::OrganTable only_prostate;
  only_prostate.add({1, "prostate", segmentation::OrganKind::soft});
  Model unknown;
  EXPECT_THROW(add_organ_models(unknown, mesh, {}, only_prostate, table, {}, {"m.msh", "o.csv", "t.csv", ""}),
               pipeline::InputError);
}

TEST(ModelOrgans, WithoutBonesTheAnteriorQuarterOfTheOuterBoundaryIsFixed) {
  const meshing::TetMesh mesh = two_organ_box();
  meshing::NodeSets sets;
  sets.sets["outer_boundary"] = prostasim::testing::box_boundary_nodes(mesh, Eigen::Vector3d::Zero(),
                                                                       Eigen::Vector3d(10.0, 20.0, 10.0));
  Model model;
  fix_anterior_quarter_without_bones(model, mesh, sets);
  std::size_t expected = 0;
  for (int node : sets.sets["outer_boundary"]) expected += mesh.nodes[static_cast<std::size_t>(node)].y() >= 15.0;
  ASSERT_GT(expected, 0u);
  EXPECT_EQ(model.fixed.nodes.size(), expected);
  for (int node : model.fixed.nodes) EXPECT_GE(mesh.nodes[static_cast<std::size_t>(node)].y(), 15.0);
  Model with_bones;
  with_bones.fixed.rigid_organs = {"pubic_bone"};
  fix_anterior_quarter_without_bones(with_bones, mesh, sets);
  EXPECT_TRUE(with_bones.fixed.nodes.empty());
}
