#pragma once
// Where each tetrahedron below the minimum dihedral sits relative to the organ boundaries (what
// the perturber and the exuder cannot change), for the stage's report.
#include <vector>

#include "prostasim/meshing/volume_mesher.hpp"

namespace prostasim::meshing::detail {

// Fills boundary_faces, boundary_vertices, materials_at_vertices, on_image_box and place of each.
void describe_sliver_places(std::vector<SliverReport>& slivers, const VolumeMeshResult& result);

}  // namespace prostasim::meshing::detail
