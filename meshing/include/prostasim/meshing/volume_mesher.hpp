#pragma once
// Multi-material tetrahedral meshing of a cleaned label map (CGAL Mesh_3 behind a plain interface).
#include <array>
#include <map>
#include <string>
#include <vector>

#include "prostasim/meshing/mesh_criteria.hpp"
#include "prostasim/meshing/tet_mesh.hpp"
#include "prostasim/segmentation/organ_table.hpp"
#include "prostasim/segmentation/volume.hpp"

namespace prostasim {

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

struct VolumeMeshResult {
  TetMesh mesh;
  std::vector<LabelledFacet> facets;
  double cell_size_mm = 0;          // the cell size the final mesh used
  std::vector<SizeTrial> trials;    // unoptimised trial meshes of the cell-size search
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
void check_label_image_for_meshing(const LabelImage& labels, const OrganTable& organs,
                                   const MeshCriteria& criteria, const std::string& source);

// Meshes the label map. With criteria.cell_size_mm <= 0 the cell size is chosen so the mesh has
// target_tet_count tetrahedra within target_tolerance: a few unoptimised trial meshes and a secant
// step on log(cell size), then one optimised final mesh. Throws UsageError when the target cannot
// be reached, InputError naming the organ when an organ gets no tetrahedra (too small or thin for
// the sizes). Nodes are in world mm (full affine, oblique included); every tetrahedron positively
// oriented (a mirroring affine flips the vertex order).
VolumeMeshResult mesh_label_image(const LabelImage& labels, const OrganTable& organs,
                                  const MeshSettings& settings, const std::string& source,
                                  bool optimise = true);

// The multi-material boundary complex alone (facet criteria only, no cell criteria, no
// optimisation): what the surface stage triangulates per organ.
VolumeMeshResult mesh_label_surfaces(const LabelImage& labels, const OrganTable& organs,
                                     const MeshCriteria& criteria, unsigned seed,
                                     const std::string& source);

}  // namespace prostasim
