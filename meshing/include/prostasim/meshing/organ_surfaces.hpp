#pragma once
// Per-organ closed triangulated surfaces cut from one multi-material boundary complex, so
// neighbouring organs share their interface triangles exactly (conforming).
//
// Coordinates: world millimetres, RAS (the NIfTI world of the label map). Every file says so:
// the binary STL header and the PLY comment carry "SPACE=RAS", the VTP a field-data string
// "SPACE" = "RAS" -- the tags 3D Slicer reads (without them Slicer assumes LPS and the models
// would appear mirrored in x and y against the label map).
#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/meshing/mesh_quality.hpp"
#include "prostasim/meshing/volume_mesher.hpp"

namespace prostasim {

struct OrganSurface {
  int organ_id = 0;
  std::string organ;
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> triangles;  // normals point out of the organ
  std::vector<int> neighbour;                 // per triangle: organ on the other side (0 = none)
};

// Cuts the complex into one surface per organ of the table (triangles with the organ on either
// side, oriented outward from it).
std::vector<OrganSurface> organ_surfaces(const TetMesh& complex_nodes,
                                         const std::vector<LabelledFacet>& facets,
                                         const OrganTable& organs);

// Polygon_mesh_processing checks (CGAL).
struct SurfaceCheck {
  bool manifold = false;             // an oriented 2-manifold triangle set as given
  long long non_manifold_vertices = 0;
  bool closed = false;
  bool self_intersecting = true;
  bool outward_oriented = false;
  long long components = 0;
  double enclosed_volume_mm3 = 0;
};
SurfaceCheck check_surface(const OrganSurface& surface);

struct SurfaceSettings {
  double target_mean_edge_mm = 4.5;
  double edge_tolerance = 0.03;  // relative, on the mean edge over all organs
  double facet_distance_mm = 1.0;
  double facet_angle_deg = 30.0;
  unsigned seed = 1;
  int max_iterations = 5;
};

struct SurfaceMeshResult {
  VolumeMeshResult complex;  // nodes + boundary facets (cells are not needed by users)
  std::vector<OrganSurface> surfaces;
  double facet_size_mm = 0;  // the CGAL facet size that gave the mean edge
  std::vector<std::pair<double, double>> iterations;  // (facet_size_mm, mean_edge_mm)
  double seconds = 0;
};

// Meshes the boundary complex, adjusting CGAL's facet size until the mean edge length over all
// surfaces is within edge_tolerance of target_mean_edge_mm (or the closest of max_iterations).
SurfaceMeshResult mesh_organ_surfaces(const LabelImage& labels, const OrganTable& organs,
                                      const SurfaceSettings& settings, const std::string& source);

// Writers (atomic). STL: binary, header names the organ and SPACE=RAS. PLY: ASCII.
void write_surface_stl(const std::filesystem::path& path, const OrganSurface& surface);
void write_surface_ply(const std::filesystem::path& path, const OrganSurface& surface);
// All organ surfaces in one VTK XML PolyData file with cell data "organ" and "neighbour_organ".
void write_surfaces_vtp(const std::filesystem::path& path, const std::vector<OrganSurface>& surfaces);
// Reads back a binary STL's triangles (for tests and peers). InputError on a bad file.
std::vector<std::array<Eigen::Vector3d, 3>> read_stl_triangles(const std::filesystem::path& path,
                                                               std::string* header = nullptr);

}  // namespace prostasim
