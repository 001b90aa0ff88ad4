#pragma once
// Volume mesh files: gmsh MSH 4.1 (through the gmsh C++ API; physical groups named after organs),
// VTU for ParaView (cell data "organ"), and node_sets.json.
#include <array>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "prostasim/meshing/tet_mesh.hpp"

namespace prostasim::meshing {

void write_mesh_msh(const std::filesystem::path& path, const TetMesh& mesh);   // atomic
// With named boundary triangle groups: each becomes a discrete surface entity holding its
// triangles and a physical group of dimension 2 of that name (tags 1, 2, ... in name order;
// triangle element tags follow the tetrahedra's).
void write_mesh_msh(const std::filesystem::path& path, const TetMesh& mesh,
                    const std::map<std::string, std::vector<std::array<int, 3>>>& surface_groups);
TetMesh read_mesh_msh(const std::filesystem::path& path);                      // InputError on bad file
// point_data: optional named nodal vectors (e.g. "displacement_mm") written as 3-component arrays.
void write_mesh_vtu(const std::filesystem::path& path, const TetMesh& mesh);   // atomic
void write_mesh_vtu(const std::filesystem::path& path, const TetMesh& mesh,
                    const std::map<std::string, std::vector<Eigen::Vector3d>>& point_data);
void write_node_sets(const std::filesystem::path& path, const NodeSets& sets); // atomic
NodeSets read_node_sets(const std::filesystem::path& path);

}  // namespace prostasim::meshing
