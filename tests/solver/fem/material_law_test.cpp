// The per-organ law: the material table's optional `law` column, model.json's per-organ "law"
// (absent: the model-wide "element", and the file keeps its old bytes), and the body's dispatch.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "fem_test_meshes.hpp"
#include "scratch_dir.hpp"
#include "prostasim/fem/elastic_body.hpp"
#include "prostasim/fem/model.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "test_paths.hpp"

namespace prostasim::fem {
using namespace prostasim::fem;
namespace {

TEST(MaterialLaw, TableColumnIsOptionalAndChecked) {
  const prostasim::testing::ScratchDir scratch("law_table");
  const auto& dir = scratch.path();
  std::ofstream(dir / "with.csv") << "organ,young_modulus_kpa,poisson_ratio,density_kg_m3,law\n"
                                     "prostate,75,0.495,1000,neo_hookean\nadipose,10,0.495,1000,\n";
  const auto with = read_material_table(dir / "with.csv");
  ASSERT_TRUE(with.at("prostate").law.has_value());
  EXPECT_EQ(*with.at("prostate").law, ElementFormulation::neo_hookean);
  EXPECT_FALSE(with.at("adipose").law.has_value());
  const auto bundled = read_material_table(prostasim::testing::source_dir() / "data/materials.csv");
  for (const auto& [name, m] : bundled) EXPECT_FALSE(m.law.has_value()) << name;
  std::ofstream(dir / "bad.csv") << "organ,young_modulus_kpa,poisson_ratio,density_kg_m3,law\n"
                                    "prostate,75,0.495,1000,mooney\n";
  try {
    read_material_table(dir / "bad.csv");
    FAIL();
  } catch (const pipeline::InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("bad.csv:2"), std::string::npos) << message;
    EXPECT_NE(message.find("neo_hookean"), std::string::npos) << message;
  }
  std::filesystem::remove_all(dir);
}

nlohmann::json old_model_json() {
  // A model file as written before per-organ laws existed.
  return nlohmann::json::parse(R"({"format": "prostasim-model", "version": 1, "mesh": "mesh.msh",
    "node_sets": "node_sets.json",
    "units": {"length": "mm", "time": "s", "mass": "kg", "force": "mN", "stress": "kPa"},
    "organs": [{"id": 1, "organ": "adipose", "kind": "soft", "young_modulus_kpa": 10.0,
                "poisson_ratio": 0.495, "density_kg_m3": 1000.0, "source": "t"},
               {"id": 2, "organ": "prostate", "kind": "soft", "young_modulus_kpa": 75.0,
                "poisson_ratio": 0.495, "density_kg_m3": 1000.0, "source": "t"}],
    "fixed": {"rigid_organs": [], "node_sets": [], "nodes": []},
    "penalty": {"enabled": false, "node_set": "outer_boundary", "direction": "tangential",
                "stiffness_per_area_kpa_per_mm": 0.0},
    "element": "corotational", "mass": "lumped", "rayleigh": {"alpha_per_s": 0.0, "beta_s": 0.0}})");
}

TEST(MaterialLaw, OldModelFileReadsAndWritesUnchanged) {
  const nlohmann::json old = old_model_json();
  const Model m = model_from_json(old, "old.json");
  EXPECT_EQ(m.element, ElementFormulation::corotational);
  for (const auto& o : m.organs) EXPECT_FALSE(o.material.law.has_value());
  EXPECT_EQ(model_to_json(m).dump(), old.dump());
}

TEST(MaterialLaw, PerOrganLawRoundTripsAndIsChecked) {
  nlohmann::json j = old_model_json();
  j["organs"][1]["law"] = "neo_hookean";
  const Model m = model_from_json(j, "m.json");
  EXPECT_FALSE(m.organs[0].material.law.has_value());
  ASSERT_TRUE(m.organs[1].material.law.has_value());
  EXPECT_EQ(*m.organs[1].material.law, ElementFormulation::neo_hookean);
  EXPECT_EQ(model_to_json(m).dump(), j.dump());
  j["element"] = "neo_hookean";
  EXPECT_EQ(model_from_json(j, "m.json").element, ElementFormulation::neo_hookean);
  j["organs"][1]["law"] = "rubber";
  try {
    model_from_json(j, "m.json");
    FAIL();
  } catch (const pipeline::InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("m.json"), std::string::npos) << message;
    EXPECT_NE(message.find("prostate"), std::string::npos) << message;
    EXPECT_NE(message.find("rubber"), std::string::npos) << message;
  }
}

TEST(MaterialLaw, BodyDispatchesPerElement) {
  meshing::BoxMeshOptions o;
  o.nx = o.ny = o.nz = 3;
  o.size_mm = Eigen::Vector3d(12, 12, 12);
  meshing::TetMesh mesh = meshing::make_box_tet_mesh(o);
  meshing::tag_tets_by_centroid(mesh, [](const Eigen::Vector3d& c) { return c.z() < 6 ? 1 : 2; },
                       {{1, "adipose"}, {2, "prostate"}});
  auto adipose = prostasim::testing::make_material(10, 0.45);
  auto prostate = prostasim::testing::make_material(75, 0.45);
  prostate.law = ElementFormulation::neo_hookean;
  ElasticBodyOptions options;
  options.formulation = ElementFormulation::corotational;
  ElasticBody mixed(mesh, {{1, adipose}, {2, prostate}}, {}, options);
  ElasticBody all_corotational(mesh, {{1, adipose}, {2, prostasim::testing::make_material(75, 0.45)}}, {}, options);
  auto prostate_nh = prostate;
  ElasticBody all_nh(mesh, {{1, [&] { auto a = adipose; a.law = ElementFormulation::neo_hookean; return a; }()},
                            {2, prostate_nh}});
  EXPECT_FALSE(mixed.is_linear());
  Eigen::VectorXd u(mixed.dof_count());
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n) {
    const Eigen::Vector3d& X = mesh.nodes[n];
    u.segment<3>(3 * n) = Eigen::Vector3d(0.1 * X.z() + 0.01 * X.x() * X.y(), -0.05 * X.x(), -0.08 * X.z());
  }
  for (int k = 0; k < static_cast<int>(mixed.active_tets().size()); ++k) {
    const bool in_prostate = mesh.tet_organ[mixed.active_tets()[k]] == 2;
    EXPECT_EQ(mixed.element_law(k), in_prostate ? ElementFormulation::neo_hookean : ElementFormulation::corotational);
    const Matrix12d expected = in_prostate ? all_nh.element_stiffness(k, u) : all_corotational.element_stiffness(k, u);
    EXPECT_EQ((mixed.element_stiffness(k, u) - expected).norm(), 0.0) << "element " << k;
  }
  // The internal force is the element-wise sum: the mixed body equals the corotational one on
  // adipose nodes that touch no prostate element, and differs from it overall.
  Eigen::VectorXd f_mixed, f_corot;
  ASSERT_TRUE(mixed.internal_force(u, f_mixed));
  ASSERT_TRUE(all_corotational.internal_force(u, f_corot));
  EXPECT_GT((f_mixed - f_corot).norm(), 1e-3 * f_corot.norm());
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n)
    if (mesh.nodes[n].z() < 1.0) {  // layer-0 cells: adipose tetrahedra only
      EXPECT_EQ((f_mixed.segment<3>(3 * n) - f_corot.segment<3>(3 * n)).norm(), 0.0)
          << "node " << n << " at " << mesh.nodes[n].transpose();
    }
}

}  // namespace
}  // namespace prostasim::fem
