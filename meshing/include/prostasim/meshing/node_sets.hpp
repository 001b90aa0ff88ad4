#pragma once
// The node sets later stages constrain or load.
#include <array>
#include <map>
#include <string>
#include <vector>

#include "prostasim/meshing/tet_mesh.hpp"
#include "prostasim/meshing/volume_mesher.hpp"
#include "prostasim/segmentation/organ_table.hpp"

namespace prostasim::meshing {

// "rigid:<organ>": every node of a tetrahedron of that rigid organ (bone and its interface).
// "rectal_lumen": nodes of boundary triangles between rectal_wall and label 0 that do not lie on
//   the image's outer box faces (the lumen is a label-0 hole through the body; where the wall
//   meets the box faces it is cut by the domain boundary, not by the lumen).
// "outer_boundary": nodes of every other domain-boundary triangle (organ against label 0).
// Sets are sorted node indices; "outer_boundary" and "rectal_lumen" are always present.
NodeSets build_node_sets(const TetMesh& mesh, const std::vector<LabelledFacet>& facets,
                         const segmentation::OrganTable& organs);

// The boundary triangles behind the node sets, for mesh.msh's surface groups (gmsh/FEniCS users
// get boundaries, not only tetrahedra): "rectal_lumen" and "outer_boundary" are exactly the
// triangles whose nodes make those sets; "rigid:<organ>" is the rigid organ's surface (every
// boundary triangle with it on one side), whose nodes are the set's nodes on that surface.
// Triangles are oriented out of their inside organ.
std::map<std::string, std::vector<std::array<int, 3>>> boundary_triangle_groups(
    const std::vector<LabelledFacet>& facets, const segmentation::OrganTable& organs);

}  // namespace prostasim::meshing
