#pragma once
// The connected pieces of a tetrahedral mesh (tetrahedra joined by shared faces). A simulation
// needs one: a piece touching nothing else and fixed nowhere moves as a rigid body, and the
// stiffness factorisation fails (not positive definite) instead of a refusal naming it.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "prostasim/meshing/tet_mesh.hpp"

namespace prostasim::meshing {

struct MeshPiece {
  long long tets = 0;
  double volume_mm3 = 0.0;
  Eigen::Vector3d centroid_mm = Eigen::Vector3d::Zero();  // volume-weighted, world mm
  std::vector<std::string> organs;                        // organ names in the piece, sorted
};

// The face-connected pieces of `mesh`, most tetrahedra first (ties: lower first tetrahedron).
std::vector<MeshPiece> mesh_pieces(const TetMesh& mesh);

// Throws InputError (exit 3) when `mesh` has more than one piece, naming `source`, the number of
// pieces, each one's tetrahedra, organs and centroid, and what to change (the segmentation).
void require_one_piece(const TetMesh& mesh, const std::string& source);

}  // namespace prostasim::meshing
