#pragma once
// A peer for the benchmark: gmsh's 3-D Delaunay mesher filling the volumes bounded by the same
// multi-material boundary triangles our mesher produced (gmsh stays inside meshing/src).
#include <vector>

#include "prostasim/meshing/tet_mesh.hpp"
#include "prostasim/meshing/volume_mesher.hpp"

namespace prostasim::meshing {

struct PeerMeshResult {
  TetMesh mesh;            // tetrahedra reoriented positively; organ ids from the volumes
  double seconds = 0;      // gmsh generate(3), optimisation included
  long long reoriented = 0;  // tetrahedra gmsh returned with negative orientation
};

// One discrete surface per organ pair, one discrete volume per organ bounded by its surfaces;
// mesh_size_max_mm caps the interior element size (gmsh Mesh.MeshSizeMax).
PeerMeshResult mesh_surfaces_with_gmsh(const TetMesh& complex_nodes,
                                       const std::vector<LabelledFacet>& facets,
                                       double mesh_size_max_mm, bool optimise = true);

}  // namespace prostasim::meshing
