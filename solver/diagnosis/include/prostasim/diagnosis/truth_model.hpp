#pragma once
// What makes the twin's "measured" data (prostasim-twin --truth). `same` is the diagnosis' own
// forward model (the inverse crime: fits recover magnitudes far better than real data allow);
// `fine-mesh` is the same segmentation meshed again by the project's mesher at >= 3x the
// tetrahedra with another seed and given the same materials, so the data differ from the
// diagnosis' model by discretisation, as real measurements differ from any model. The markers
// and the guide keep their world positions (they are embedded again in the truth's mesh; the
// guide pose resolved on the diagnosis' model is reused as is); `calculix` is CalculiX on the
// model's own mesh with another law and another solver, loaded by the guide's contact nodes
// driven along the model's linear run (calculix_truth.hpp).
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "prostasim/contact/marker_embedding.hpp"
#include "prostasim/diagnosis/calculix_truth.hpp"
#include "prostasim/scenario/scenario_model.hpp"

namespace prostasim::diagnosis {

enum class TruthKind { same, fine_mesh, calculix };

// "same" | "fine-mesh" | "calculix"; UsageError naming --truth otherwise.
TruthKind truth_kind_from_string(const std::string& text);
std::string to_string(TruthKind kind);

struct TruthOptions {
  std::string kind = "same";
  // fine-mesh: the segmentation to mesh (a cleaned label map with canonical ids); empty: the
  // input recorded in mesh_quality.json beside the model's mesh (relative paths are tried from
  // the current folder, then from the mesh folder's parent).
  std::string labels;
  // fine-mesh: where the truth's mesh and model are kept (and found again by later trials);
  // empty: truth_mesh/ in the twin's output folder.
  std::string mesh_dir;
  // fine-mesh: the truth mesh's target tetrahedron count over the model mesh's (the mesher's
  // tolerance applies; fewer than 3x is refused).
  double tet_ratio = 3.5;
  // fine-mesh: the mesher's seed; < 0: the model mesh's seed + 1.
  long long seed = -1;
  // fine-mesh: > 0: every truth mesh is made at this cell size (mm), whatever its seed, instead of
  // a cell size searched per seed for the target count. The search stops anywhere in the count's
  // tolerance, so its meshes differ in resolution too (full-size phantom, 3.5x: 3.99-4.25 mm), and
  // the coarsest and finest of them were the outliers of their error along the stiffness factors.
  double cell_size_mm = 0.0;
  // calculix: the law ccx makes the data with ("neo_hookean": NLGEOM NEO HOOKE; "linear") and
  // the first increment of each of its steps as a fraction 1 / calculix_increments.
  std::string law = "neo_hookean";
  int calculix_increments = 2;
  // calculix: how ccx loads the tissue ("driven" or "contact"), contact's penalty and guide mesh,
  // and a folder to keep ccx's deck and files in (empty: a temporary one, removed after success).
  std::string calculix_loading = "driven";
  double calculix_contact_penalty_kpa_per_mm = 1e6;
  int calculix_guide_segments = 64;
  std::string calculix_dir;
  // calculix: a folder of finished ccx runs, reused for a byte-identical deck (empty: none).
  std::string calculix_cache;
};

struct TruthModel {
  TruthKind kind = TruthKind::same;
  std::optional<scenario::ScenarioModel> model;  // fine-mesh: the truth's own model
  std::optional<CalculixTruthOptions> calculix;   // calculix: how ccx makes the indentation
  nlohmann::json record = nlohmann::json::object();  // what made the data, for truth.json
};

// The truth the options ask for on the model file `model_path` (the diagnosis' model). For
// fine-mesh, meshes the segmentation (or reuses the mesh_dir's when it was made from the same
// model mesh, segmentation and settings) and writes mesh.msh, node_sets.json, mesh_quality.json,
// model.json and truth_mesh.json there. For calculix, checks that ccx is there (InputError
// naming --truth otherwise) and that the law is linear or neo_hookean (UsageError). InputError naming the file and the option to change when
// the segmentation or the recorded mesh settings cannot be used.
TruthModel make_truth_model(const TruthOptions& options, const std::string& model_path,
                            const std::filesystem::path& out_dir);

// The seed prostasim-mesh recorded for the model file's mesh (its mesh_quality.json; 1 when
// there is none): refined meshes of the same segmentation take other seeds.
long long model_mesh_seed(const std::string& model_path);

// The largest distance between a marker's world position and its embedding in the truth's mesh
// (0 when every marker lies inside a tetrahedron); recorded so the data's markers are known to
// sit where the diagnosis' markers are.
double marker_embedding_distance_mm(const scenario::ScenarioModel& model,
                                    const std::vector<contact::MarkerDefinition>& markers, double tolerance_mm);

}  // namespace prostasim::diagnosis
