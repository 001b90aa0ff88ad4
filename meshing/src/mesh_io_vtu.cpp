// VTU (VTK XML unstructured grid, ASCII) for ParaView and 3D Slicer, with cell data "organ" and
// field data SPACE = RAS.
#include <sstream>

#include <fmt/format.h>

#include "prostasim/meshing/mesh_io.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::meshing {

void write_mesh_vtu(const std::filesystem::path& path, const TetMesh& mesh,
                    const std::map<std::string, std::vector<Eigen::Vector3d>>& point_vectors) {
  PROSTASIM_CHECK(mesh.tet_organ.size() == mesh.tets.size(), pipeline::InternalError,
                  "write_mesh_vtu: one organ id per tetrahedron expected");
  for (const auto& [name, values] : point_vectors)
    PROSTASIM_CHECK(values.size() == mesh.nodes.size(), pipeline::InternalError,
                    fmt::format("write_mesh_vtu: point data '{}' has {} values for {} nodes", name,
                                values.size(), mesh.nodes.size()));
  std::ostringstream out;
  out.precision(17);
  out << "<?xml version=\"1.0\"?>\n"
         "<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
         "  <UnstructuredGrid>\n"
         "    <FieldData>\n"
         // "SPACE" = "RAS" as a VTK string array (characters as bytes, NUL-terminated): 3D Slicer
         // reads it (vtkMRMLModelStorageNode); without it Slicer takes the nodes for LPS and shows
         // the mesh mirrored in x and y against the label map.
         "      <DataArray type=\"String\" Name=\"SPACE\" NumberOfTuples=\"1\" format=\"ascii\">"
         "82 65 83 0</DataArray>\n"
         "    </FieldData>\n";
  out << fmt::format("    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n", mesh.nodes.size(),
                     mesh.tets.size());
  out << "      <Points>\n        <DataArray type=\"Float64\" NumberOfComponents=\"3\" "
         "format=\"ascii\">\n";
  for (const auto& p : mesh.nodes) out << p[0] << ' ' << p[1] << ' ' << p[2] << '\n';
  out << "        </DataArray>\n      </Points>\n";
  out << "      <Cells>\n        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
  for (const auto& t : mesh.tets) out << t[0] << ' ' << t[1] << ' ' << t[2] << ' ' << t[3] << '\n';
  out << "        </DataArray>\n        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n";
  for (std::size_t i = 1; i <= mesh.tets.size(); ++i) out << 4 * i << '\n';
  out << "        </DataArray>\n        <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n";
  for (std::size_t i = 0; i < mesh.tets.size(); ++i) out << "10\n";  // VTK_TETRA
  out << "        </DataArray>\n      </Cells>\n";
  out << "      <CellData Scalars=\"organ\">\n        <DataArray type=\"Int32\" Name=\"organ\" "
         "format=\"ascii\">\n";
  for (int organ : mesh.tet_organ) out << organ << '\n';
  out << "        </DataArray>\n      </CellData>\n";
  if (!point_vectors.empty()) {
    out << "      <PointData>\n";
    for (const auto& [name, values] : point_vectors) {
      out << fmt::format("        <DataArray type=\"Float64\" Name=\"{}\" NumberOfComponents=\"3\" "
                         "format=\"ascii\">\n", name);
      for (const auto& v : values) out << v[0] << ' ' << v[1] << ' ' << v[2] << '\n';
      out << "        </DataArray>\n";
    }
    out << "      </PointData>\n";
  }
  out << "    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n";
  pipeline::write_text_atomic(path, out.str());
}

void write_mesh_vtu(const std::filesystem::path& path, const TetMesh& mesh) {
  write_mesh_vtu(path, mesh, {});
}

}  // namespace prostasim::meshing
