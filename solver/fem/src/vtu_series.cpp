#include "prostasim/fem/vtu_series.hpp"

#include <cstdint>
#include <cstring>
#include <fstream>

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/timing.hpp"

namespace fs = std::filesystem;

namespace prostasim::fem {
namespace {

// VTK's inline binary: base64 of (UInt32 byte count, raw little-endian data).
std::string base64_block(const void* data, std::size_t bytes) {
  static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string raw(4 + bytes, '\0');
  const std::uint32_t header = static_cast<std::uint32_t>(bytes);
  std::memcpy(raw.data(), &header, 4);
  std::memcpy(raw.data() + 4, data, bytes);
  std::string out;
  out.reserve((raw.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < raw.size(); i += 3) {
    const std::uint32_t v = (static_cast<unsigned char>(raw[i]) << 16) |
                            (static_cast<unsigned char>(raw[i + 1]) << 8) |
                            static_cast<unsigned char>(raw[i + 2]);
    out += table[(v >> 18) & 63];
    out += table[(v >> 12) & 63];
    out += table[(v >> 6) & 63];
    out += table[v & 63];
  }
  if (i < raw.size()) {
    std::uint32_t v = static_cast<unsigned char>(raw[i]) << 16;
    if (i + 1 < raw.size()) v |= static_cast<unsigned char>(raw[i + 1]) << 8;
    out += table[(v >> 18) & 63];
    out += table[(v >> 12) & 63];
    out += i + 1 < raw.size() ? table[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

template <typename T>
std::string data_array(const char* type, const char* name, int components, const std::vector<T>& values) {
  std::string s = fmt::format("        <DataArray type=\"{}\" Name=\"{}\"", type, name);
  if (components > 1) s += fmt::format(" NumberOfComponents=\"{}\"", components);
  s += " format=\"binary\">\n          ";
  s += base64_block(values.data(), values.size() * sizeof(T));
  s += "\n        </DataArray>\n";
  return s;
}

// The parts of a VTU that only depend on the mesh: everything before the point data (points,
// cells) and after it (cell data). Why apart: a series writes them once per frame, and encoding
// them was most of a frame's cost; the displacement alone changes.
std::pair<std::string, std::string> vtu_mesh_parts(const meshing::TetMesh& mesh) {
  std::vector<double> points(3 * mesh.nodes.size());
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n)
    for (int a = 0; a < 3; ++a) points[3 * n + a] = mesh.nodes[n][a];
  std::vector<std::int64_t> connectivity, offsets;
  std::vector<std::uint8_t> types(mesh.tets.size(), 10);  // VTK_TETRA
  std::vector<std::int32_t> organ(mesh.tet_organ.begin(), mesh.tet_organ.end());
  connectivity.reserve(4 * mesh.tets.size());
  for (std::size_t t = 0; t < mesh.tets.size(); ++t) {
    for (int n : mesh.tets[t]) connectivity.push_back(n);
    offsets.push_back(static_cast<std::int64_t>(4 * (t + 1)));
  }
  std::string s;
  s += "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" "
       "byte_order=\"LittleEndian\" header_type=\"UInt32\">\n  <UnstructuredGrid>\n";
  // Field data SPACE = RAS (a VTK string array: the characters as bytes, NUL-terminated), the tag
  // 3D Slicer reads; without it Slicer takes the nodes for LPS and shows the field mirrored.
  s += "    <FieldData>\n      <DataArray type=\"String\" Name=\"SPACE\" NumberOfTuples=\"1\" "
       "format=\"ascii\">82 65 83 0</DataArray>\n    </FieldData>\n";
  s += fmt::format("    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n", mesh.nodes.size(), mesh.tets.size());
  s += "      <Points>\n" + data_array("Float64", "Points", 3, points) + "      </Points>\n";
  s += "      <Cells>\n" + data_array("Int64", "connectivity", 1, connectivity) +
       data_array("Int64", "offsets", 1, offsets) + data_array("UInt8", "types", 1, types) + "      </Cells>\n";
  std::string tail = "      <CellData Scalars=\"organ\">\n" + data_array("Int32", "organ", 1, organ) +
                     "      </CellData>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n";
  return {std::move(s), std::move(tail)};
}

void write_vtu(const fs::path& path, const meshing::TetMesh& mesh, const std::pair<std::string, std::string>& parts,
               const Eigen::VectorXd& u) {
  PROSTASIM_CHECK(u.size() == 3 * static_cast<Eigen::Index>(mesh.nodes.size()), pipeline::InternalError,
                  "displacement field does not match the mesh");
  const std::vector<double> displacement(u.data(), u.data() + u.size());
  pipeline::write_text_atomic(path, parts.first + "      <PointData Vectors=\"displacement_mm\">\n" +
                              data_array("Float64", "displacement_mm", 3, displacement) + "      </PointData>\n" +
                              parts.second);
}

}  // namespace

void write_displacement_vtu(const fs::path& path, const meshing::TetMesh& mesh, const Eigen::VectorXd& u) {
  write_vtu(path, mesh, vtu_mesh_parts(mesh), u);
}

VtuSeries::VtuSeries(fs::path folder, std::string stem, const meshing::TetMesh& mesh)
    : folder_(std::move(folder)), stem_(std::move(stem)), mesh_(&mesh) {
  pvd_ = folder_ / (stem_ + ".pvd");
  pipeline::Stopwatch clock;
  mesh_parts_ = vtu_mesh_parts(mesh);
  seconds_ += clock.seconds();
  fs::create_directories(folder_ / stem_);
}

void VtuSeries::add(double time_s, const Eigen::VectorXd& displacement_mm) {
  pipeline::Stopwatch clock;
  const std::string relative = fmt::format("{}/{}_{:05d}.vtu", stem_, stem_, size());
  write_vtu(folder_ / relative, *mesh_, mesh_parts_, displacement_mm);
  entries_.emplace_back(time_s, relative);
  std::string pvd =
      "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
      "  <Collection>\n";
  for (const auto& [t, file] : entries_)
    pvd += fmt::format("    <DataSet timestep=\"{}\" group=\"\" part=\"0\" file=\"{}\"/>\n", t, file);
  pvd += "  </Collection>\n</VTKFile>\n";
  pipeline::write_text_atomic(pvd_, pvd);
  seconds_ += clock.seconds();
}

}  // namespace prostasim::fem
