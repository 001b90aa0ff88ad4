#include "prostasim/diagnosis/truth_model.hpp"

#include <cmath>
#include <iostream>

#include <fmt/format.h>

#include "prostasim/fem/model.hpp"
#include "prostasim/fem/model_organs.hpp"
#include "prostasim/meshing/mesh_io.hpp"
#include "prostasim/meshing/mesh_quality.hpp"
#include "prostasim/meshing/mesh_report.hpp"
#include "prostasim/meshing/node_sets.hpp"
#include "prostasim/meshing/volume_mesher.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/hashing.hpp"
#include "prostasim/pipeline/heartbeat.hpp"
#include "prostasim/pipeline/timing.hpp"
#include "prostasim/segmentation/nifti_io.hpp"

namespace fs = std::filesystem;

namespace prostasim::diagnosis {

TruthKind truth_kind_from_string(const std::string& text) {
  if (text == "same") return TruthKind::same;
  if (text == "fine-mesh") return TruthKind::fine_mesh;
  if (text == "calculix") return TruthKind::calculix;
  throw pipeline::UsageError(fmt::format("--truth \"{}\": give same, fine-mesh or calculix", text));
}

std::string to_string(TruthKind kind) {
  switch (kind) {
    case TruthKind::same: return "same";
    case TruthKind::fine_mesh: return "fine-mesh";
    case TruthKind::calculix: return "calculix";
  }
  return "same";
}

namespace {

// The model mesh's own settings as prostasim-mesh recorded them (mesh_quality.json beside it),
// or the mesher's defaults when there is no such file.
struct ModelMeshRecord {
  fs::path mesh_path, quality_path;
  nlohmann::json quality;  // null when missing
};

ModelMeshRecord model_mesh_record(const fem::Model& model, const std::string& model_path) {
  ModelMeshRecord r;
  r.mesh_path = fs::path(model_path).parent_path() / model.mesh;
  r.quality_path = r.mesh_path.parent_path() / "mesh_quality.json";
  if (fs::exists(r.quality_path)) r.quality = pipeline::read_json_file(r.quality_path);
  return r;
}

long long seed_of(const ModelMeshRecord& r) { return r.quality.is_null() ? 1 : r.quality.value("seed", 1LL); }

fs::path find_labels(const TruthOptions& o, const ModelMeshRecord& r) {
  if (!o.labels.empty()) {
    PROSTASIM_CHECK(fs::exists(o.labels), pipeline::InputError, fmt::format("--truth-labels {}: no such file", o.labels));
    return o.labels;
  }
  PROSTASIM_CHECK(!r.quality.is_null() && r.quality.contains("input"), pipeline::InputError,
                  fmt::format("--truth fine-mesh: {} is missing or records no input label map; give --truth-labels "
                              "(the segmentation the model was meshed from)",
                              r.quality_path.string()));
  const fs::path recorded = r.quality.at("input").get<std::string>();
  for (const fs::path& candidate : {recorded, r.mesh_path.parent_path().parent_path() / recorded})
    if (fs::exists(candidate)) return candidate;
  throw pipeline::InputError(fmt::format("--truth fine-mesh: the label map {} recorded in {} is not found (from here or from {}); "
                               "give --truth-labels",
                               recorded.string(), r.quality_path.string(),
                               r.mesh_path.parent_path().parent_path().string()));
}

// The organ table of the segmentation as the model knows it (ids, names, rigid or soft): the
// same organs the model mesh was made of.
segmentation::OrganTable organ_table_of(const fem::Model& model) {
  segmentation::OrganTable table;
  for (const auto& organ : model.organs)
    table.add({organ.id, organ.name, organ.rigid ? segmentation::OrganKind::rigid : segmentation::OrganKind::soft});
  return table;
}

// The truth mesh's settings: the model mesh's criteria with every size shrunk by the cube root of
// the ratio (the whole discretisation refined, surface included), the target count the ratio
// times the model's, another seed.
meshing::MeshSettings fine_mesh_settings(const TruthOptions& o, const ModelMeshRecord& r, long long model_tets) {
  meshing::MeshSettings s;
  const nlohmann::json criteria = r.quality.is_null() ? nlohmann::json::object() : r.quality.value("criteria", nlohmann::json::object());
  meshing::MeshCriteria& c = s.criteria;
  const double shrink = std::cbrt(o.tet_ratio);
  const double facet_size = criteria.value("facet_size_mm_used", criteria.value("facet_size_mm", 0.0));
  const double facet_distance = criteria.value("facet_distance_mm_used", criteria.value("facet_distance_mm", 0.0));
  c.facet_size_mm = facet_size > 0.0 ? facet_size / shrink : 0.0;
  c.facet_distance_mm = facet_distance > 0.0 ? facet_distance / shrink : 0.0;
  c.facet_angle_deg = criteria.value("facet_angle_deg", c.facet_angle_deg);
  c.cell_radius_edge_ratio = criteria.value("cell_radius_edge_ratio", c.cell_radius_edge_ratio);
  c.label_smoothing_sigma_mm = criteria.value("label_smoothing_sigma_mm", c.label_smoothing_sigma_mm);
  c.thin_organ_distance_factor = criteria.value("thin_organ_distance_factor", c.thin_organ_distance_factor);
  c.cell_size_mm = o.cell_size_mm > 0.0 ? o.cell_size_mm : 0.0;  // 0: searched for the target count
  c.target_tet_count = static_cast<std::int64_t>(std::ceil(o.tet_ratio * static_cast<double>(model_tets)));
  c.target_tolerance = std::min(0.1, criteria.value("target_tolerance", 0.1));
  s.seed = static_cast<unsigned>(o.seed >= 0 ? o.seed : seed_of(r) + 1);
  return s;
}

// The model file on the truth mesh: the diagnosis' model's organs and materials, boundary
// conditions and element, with the node sets of the new mesh (the materials stage's steps 3-4
// without its tables: the materials are the model's, the same segmentation's).
fem::Model fine_model(const fem::Model& model, const meshing::TetMesh& mesh, const meshing::NodeSets& sets, const std::string& where) {
  fem::Model fine = model;
  fine.mesh = "mesh.msh";
  fine.node_sets = "node_sets.json";
  fine.fixed.nodes.clear();
  if (!model.fixed.nodes.empty()) {
    PROSTASIM_CHECK(model.fixed.rigid_organs.empty(), pipeline::InputError,
                    fmt::format("--truth fine-mesh: {} fixes nodes by index, which do not exist on another mesh; fix "
                                "organs or node sets instead",
                                where));
    fem::fix_anterior_quarter_without_bones(fine, mesh, sets);
  }
  return fine;
}

}  // namespace

TruthModel make_truth_model(const TruthOptions& o, const std::string& model_path, const fs::path& out_dir) {
  TruthModel truth;
  truth.kind = truth_kind_from_string(o.kind);
  truth.record = {{"kind", to_string(truth.kind)}};
  if (truth.kind == TruthKind::same) {
    truth.record["model"] = model_path;
    return truth;
  }
  if (truth.kind == TruthKind::calculix) {
    PROSTASIM_CHECK(o.law == "neo_hookean" || o.law == "linear", pipeline::UsageError,
                    fmt::format("--truth-law \"{}\": give neo_hookean or linear", o.law));
    CalculixTruthOptions c;
    c.neo_hookean = o.law == "neo_hookean";
    c.increments = o.calculix_increments;
    PROSTASIM_CHECK(c.increments >= 1, pipeline::UsageError, "--truth-increments must be >= 1");
    PROSTASIM_CHECK(o.calculix_loading == "driven" || o.calculix_loading == "contact", pipeline::UsageError,
                    fmt::format("--truth-loading \"{}\": give driven or contact", o.calculix_loading));
    PROSTASIM_CHECK(o.calculix_contact_penalty_kpa_per_mm > 0.0, pipeline::UsageError,
                    "--truth-contact-penalty must be positive (kPa/mm)");
    PROSTASIM_CHECK(o.calculix_guide_segments >= 16, pipeline::UsageError, "--truth-guide-segments must be >= 16");
    c.loading = o.calculix_loading;
    c.contact_penalty_kpa_per_mm = o.calculix_contact_penalty_kpa_per_mm;
    c.guide_segments = o.calculix_guide_segments;
    c.work_dir = o.calculix_dir;
    c.cache_dir = o.calculix_cache;
    truth.record.update({{"model", model_path}, {"law", o.law}, {"ccx_version", calculix_version()}});
    // CalculiX's C3D4 takes the volumetric strain per element whatever the model's option: say so
    // when the model averages it at the nodes (the key only then: default records keep their bytes).
    if (fem::read_model(model_path).volumetric != fem::VolumetricStrain::element)
      truth.record["volumetric"] = "element (CalculiX C3D4; the model's is nodal_average)";
    truth.calculix = c;
    return truth;
  }
  PROSTASIM_CHECK(o.cell_size_mm >= 0.0, pipeline::UsageError,
                  fmt::format("--truth-cell-size-mm {} must be >= 0 (0: searched for the target count)", o.cell_size_mm));
  PROSTASIM_CHECK(o.tet_ratio >= 3.0, pipeline::UsageError,
                  fmt::format("--truth-tet-ratio {} must be >= 3 (the truth mesh needs >= 3x the tetrahedra)", o.tet_ratio));
  const fem::Model model = fem::read_model(model_path);
  const ModelMeshRecord r = model_mesh_record(model, model_path);
  const fs::path labels_path = find_labels(o, r);
  const long long model_tets = static_cast<long long>(meshing::read_mesh_msh(r.mesh_path).tet_count());
  const meshing::MeshSettings settings = fine_mesh_settings(o, r, model_tets);
  const nlohmann::json key = {{"model_mesh_sha256", pipeline::sha256_file_hex(r.mesh_path)},
                              {"labels_sha256", pipeline::sha256_file_hex(labels_path)},
                              {"model_sha256", pipeline::sha256_file_hex(model_path)},
                              {"tet_ratio", o.tet_ratio},
                              {"seed", settings.seed},
                              {"criteria", to_json(settings.criteria)}};
  const fs::path dir = o.mesh_dir.empty() ? out_dir / "truth_mesh" : fs::path(o.mesh_dir);
  const fs::path record_path = dir / "truth_mesh.json";
  nlohmann::json record;
  if (fs::exists(record_path) && fs::exists(dir / "model.json")) record = pipeline::read_json_file(record_path);
  if (record.is_object() && record.value("key", nlohmann::json()) == key) {
    std::cout << fmt::format("truth: the fine mesh in {} (made earlier from the same model mesh and segmentation)\n",
                             dir.string());
  } else {
    const std::string size = settings.criteria.cell_size_mm > 0.0
                                 ? fmt::format("at cell size {} mm", settings.criteria.cell_size_mm)
                                 : fmt::format("to {} tetrahedra", settings.criteria.target_tet_count);
    std::cout << fmt::format("truth: meshing {} {} (model mesh {}, seed {}) into {}\n", labels_path.string(), size,
                             model_tets, settings.seed, dir.string());
    pipeline::Stopwatch watch;
    const segmentation::LabelImage labels = segmentation::read_label_image(labels_path);
    const segmentation::OrganTable organs = organ_table_of(model);
    validate(settings);
    meshing::MeshSettings with_progress = settings;
    with_progress.progress = pipeline::print_progress_line;  // the mesher's lines and its heartbeat
    const meshing::VolumeMeshResult result =
        meshing::mesh_label_image(labels, organs, with_progress, labels_path.string());
    const meshing::MeshQuality quality = meshing::compute_mesh_quality(result.mesh, result.facets, result.organ_voxel_volume_mm3);
    PROSTASIM_CHECK(quality.inverted == 0, pipeline::InternalError,
                    fmt::format("{} inverted tetrahedra in the truth mesh", quality.inverted));
    const long long tets = static_cast<long long>(result.mesh.tet_count());
    PROSTASIM_CHECK(tets >= 3 * model_tets, pipeline::InputError,
                    fmt::format("--truth fine-mesh: the truth mesh of {} has {} tetrahedra, fewer than 3x the model's "
                                "{}; raise --truth-tet-ratio",
                                labels_path.string(), tets, model_tets));
    const meshing::NodeSets sets = meshing::build_node_sets(result.mesh, result.facets, organs);
    fs::create_directories(dir);
    meshing::write_mesh_msh(dir / "mesh.msh", result.mesh, meshing::boundary_triangle_groups(result.facets, organs));
    meshing::write_node_sets(dir / "node_sets.json", sets);
    pipeline::write_json_atomic(dir / "mesh_quality.json", meshing::mesh_quality_report(labels_path.string(), settings, result, quality, sets,
                                                                     {true, watch.seconds(), 0.0, 0.0}));
    fem::write_model(dir / "model.json", fine_model(model, result.mesh, sets, model_path));
    record = {{"key", key},
              {"nodes", result.mesh.node_count()},
              {"tets", tets},
              {"mesh_sha256", pipeline::sha256_file_hex(dir / "mesh.msh")},
              {"meshing_s", watch.seconds()}};
    pipeline::write_json_atomic(record_path, record);  // last: the folder is complete
    std::cout << fmt::format("truth: {} nodes, {} tetrahedra in {:.1f} s\n", result.mesh.node_count(), tets,
                             watch.seconds());
  }
  truth.model = scenario::read_scenario_model(dir / "model.json");
  truth.record.update({{"model", (dir / "model.json").string()},
                       {"labels", labels_path.string()},
                       {"labels_sha256", key["labels_sha256"]},
                       {"model_mesh", r.mesh_path.string()},
                       {"model_mesh_sha256", key["model_mesh_sha256"]},
                       {"model_mesh_tets", model_tets},
                       {"tet_ratio_target", o.tet_ratio},
                       {"mesh_tets", record.at("tets")},
                       {"mesh_nodes", record.at("nodes")},
                       {"mesh_seed", settings.seed},
                       {"mesh_sha256", record.at("mesh_sha256")},
                       {"criteria", key["criteria"]}});
  if (truth.model->volumetric != fem::VolumetricStrain::element)
    truth.record["volumetric"] = to_string(truth.model->volumetric);  // the model's, carried to the truth mesh
  return truth;
}

long long model_mesh_seed(const std::string& model_path) {
  return seed_of(model_mesh_record(fem::read_model(model_path), model_path));
}

double marker_embedding_distance_mm(const scenario::ScenarioModel& model,
                                    const std::vector<contact::MarkerDefinition>& markers, double tolerance_mm) {
  double worst = 0.0;
  for (const auto& m : contact::embed_markers(model.mesh, markers, tolerance_mm, model.source))
    worst = std::max(worst, (m.point.embedded_position_mm - m.marker.position_mm).norm());
  return worst;
}

}  // namespace prostasim::diagnosis
