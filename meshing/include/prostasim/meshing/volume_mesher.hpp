#pragma once
// Multi-material tetrahedral meshing of a cleaned label map (CGAL Mesh_3 behind a plain interface).
#include <array>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "prostasim/meshing/mesh_criteria.hpp"
#include "prostasim/meshing/tet_mesh.hpp"
#include "prostasim/segmentation/organ_table.hpp"
#include "prostasim/segmentation/volume.hpp"

namespace prostasim::meshing {

// A triangle of the multi-material boundary complex, in world mm, oriented so its normal points
// out of `inside_organ` into `outside_organ` (0 = outside the domain). Interfaces between two
// organs appear once.
struct LabelledFacet {
  std::array<int, 3> nodes{};
  int inside_organ = 0;
  int outside_organ = 0;
  bool on_image_box = false;  // lies on a face of the image's bounding box (outer box face)
};

struct SizeTrial {
  double cell_size_mm = 0;  // 0: no cell size bound
  long long tets = 0;
  double seconds = 0;
};

// One perturb + exude round of the optimiser.
struct OptimisationRoundReport {
  double perturb_bound_reached_deg = 0;  // the last sliver bound CGAL's perturber reached
  long long perturb_attempts = 0;
  double min_dihedral_deg = 0;  // after the round
  double perturb_seconds = 0, exude_seconds = 0;
  bool final_pass = false;  // a one-step pass at the documented minimum dihedral
  // > 0: the first round after a local refinement around this many tetrahedra below the
  // minimum, which added refined_points vertices (MeshOptimisation::sliver_refinements).
  int refined_slivers = 0;
  long long refined_points = 0;
};

// A tetrahedron below the documented minimum dihedral angle (MeshOptimisation::min_dihedral_deg).
struct SliverReport {
  long long tet = 0;
  int organ_id = 0;
  std::string organ;
  double min_dihedral_deg = 0;
  Eigen::Vector3d centroid_mm = Eigen::Vector3d::Zero();  // world mm
  // Near which feature: its faces and vertices on organ boundaries (the outside included), the
  // most materials around one of its vertices (3 or more: a junction curve), and whether a vertex
  // lies on the image's box; `place` says it in words.
  int boundary_faces = 0, boundary_vertices = 0, materials_at_vertices = 0;
  bool on_image_box = false;
  std::string place;
};

nlohmann::json to_json(const std::vector<OptimisationRoundReport>& rounds);
nlohmann::json to_json(const std::vector<SliverReport>& slivers);  // place in world mm

struct VolumeMeshResult {
  TetMesh mesh;
  std::vector<LabelledFacet> facets;
  double cell_size_mm = 0;          // the cell size the final mesh used (0: no cell size bound)
  double facet_size_mm_used = 0;    // the facet criteria the final mesh used (auto resolved)
  double facet_distance_mm_used = 0;
  std::vector<OptimisationRoundReport> optimisation_rounds;
  std::vector<SliverReport> slivers;  // worst first; empty when the documented minimum holds
  std::vector<SizeTrial> trials;    // each refinement's count (facet-only trials and cell sizes)
  double trial_seconds = 0;
  double refine_seconds = 0, lloyd_seconds = 0, odt_seconds = 0, perturb_seconds = 0,
         exude_seconds = 0;
  // Facets whose CGAL surface patch index disagrees with the subdomains of the cells either side.
  long long patch_mismatches = 0;
  std::map<int, double> organ_voxel_volume_mm3;  // organ id -> voxel count x voxel volume
};

// Checks the label map against the organ table: every non-zero label is an organ of the table
// (InputError naming the label), every organ of the table has voxels (InputError naming the
// organ), labels fit in 0..255, and the sizes fit the labelled domain (UsageError naming the
// setting). `source` names the input in messages.
void check_label_image_for_meshing(const segmentation::LabelImage& labels, const segmentation::OrganTable& organs,
                                   const MeshCriteria& criteria, const std::string& source);

// Meshes the label map. Facet size and distance <= 0 are chosen from the input (4.5 mm; the larger
// of 1 mm and half the largest voxel spacing), coarsened together (up to 3x) when the facet
// criteria alone give more than target_tet_count. With criteria.cell_size_mm <= 0 the cell size
// is then chosen so the mesh has target_tet_count tetrahedra within target_tolerance: the same
// triangulation is refined further to smaller cell sizes (secant on log count against log cell
// size) and optimised once. Throws UsageError when the target cannot be reached (the message
// names the input's voxel size and thinnest organ and the settings to change), InputError
// naming the organ when an organ gets no tetrahedra or loses half its volume (too small or thin
// for the sizes). Nodes are in world mm (full affine, oblique included); every tetrahedron positively
// oriented (a mirroring affine flips the vertex order). When the optimised minimum dihedral
// stays below optimisation.min_dihedral_deg with a sliver bound under min_dihedral_deg + 1, the
// image is meshed once more with that bound (same seed), and the second mesh is returned.
// Throws InputError when the mesh falls apart in several face-connected pieces (require_one_piece
// of mesh_pieces.hpp: nothing could hold the smaller ones in a simulation).
VolumeMeshResult mesh_label_image(const segmentation::LabelImage& labels, const segmentation::OrganTable& organs,
                                  const MeshSettings& settings, const std::string& source,
                                  bool optimise = true);

// The multi-material boundary complex alone (facet criteria only, no cell criteria, no
// optimisation): what the surface stage triangulates per organ. `organ_facet_size_mm` (organ id
// -> size) gives organs their own facet size (a patch between two takes the geometric mean);
// organs not in it use criteria.facet_size_mm. `organ_facet_distance_mm` likewise replaces an
// organ's facet distance (a patch takes the tighter of its two organs').
VolumeMeshResult mesh_label_surfaces(const segmentation::LabelImage& labels, const segmentation::OrganTable& organs,
                                     const MeshCriteria& criteria, unsigned seed,
                                     const std::string& source,
                                     const std::map<int, double>& organ_facet_size_mm = {},
                                     const std::map<int, double>& organ_facet_distance_mm = {});

}  // namespace prostasim::meshing
