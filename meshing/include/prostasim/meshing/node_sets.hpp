#pragma once
// The node sets later stages constrain or load.
#include <vector>

#include "prostasim/meshing/tet_mesh.hpp"
#include "prostasim/meshing/volume_mesher.hpp"
#include "prostasim/segmentation/organ_table.hpp"

namespace prostasim {

// "rigid:<organ>": every node of a tetrahedron of that rigid organ (bone and its interface).
// "rectal_lumen": nodes of boundary triangles between rectal_wall and label 0 that do not lie on
//   the image's outer box faces (the lumen is a label-0 hole through the body; where the wall
//   meets the box faces it is cut by the domain boundary, not by the lumen).
// "outer_boundary": nodes of every other domain-boundary triangle (organ against label 0).
// Sets are sorted node indices; "outer_boundary" and "rectal_lumen" are always present.
NodeSets build_node_sets(const TetMesh& mesh, const std::vector<LabelledFacet>& facets,
                         const OrganTable& organs);

}  // namespace prostasim
