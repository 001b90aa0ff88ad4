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
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/meshing/mesh_quality.hpp"
#include "prostasim/meshing/volume_mesher.hpp"

namespace prostasim::meshing {

struct OrganSurface {
  int organ_id = 0;
  std::string organ;
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> triangles;  // normals point out of the organ
  std::vector<int> neighbour;                 // per triangle: organ on the other side (0 = none)
  // Where the organ touches itself (split_organ_umbrellas): points added, one per further fan of
  // faces at a node of the complex, and the edges where 4, 6, ... of its faces met.
  long long points_added = 0;
  long long crowded_edges = 0;
};

// An organ's boundary faces (nodes of the complex, outward) with every fan of faces around a node
// given its own point: at an edge where the organ touches itself, the two faces bounding one
// wedge of its tetrahedra (found by walking through them, complex.tets and tet_organ) are paired.
// Gives a closed oriented 2-manifold triangle set when the faces are a closed 2-cycle; with
// nothing to split the points are the nodes in order of first use.
struct OrganUmbrellas {
  std::vector<std::array<int, 3>> triangles;  // point indices
  std::vector<int> point_node;                // point -> node of the complex
  long long points_added = 0;                 // points beyond one per node
  long long crowded_edge_sides = 0;           // face pairs matched at edges with more than two faces
};
// Where two wedges touching along an edge still share both its end points after that (the fans
// at both ends pass through both wedges), the index edge has four faces: CGAL's
// PMP::duplicate_non_manifold_edges_in_polygon_soup splits it (the points it adds appended, the
// triangles renumbered, their orientation kept); returns the points added, 0 for a manifold set.
long long split_non_manifold_edges(std::vector<Eigen::Vector3d>& vertices, std::vector<std::array<int, 3>>& triangles);
OrganUmbrellas split_organ_umbrellas(const std::vector<std::array<int, 3>>& triangles, const TetMesh& complex,
                                     int organ_id);

// Cuts the complex into one surface per organ of the table (triangles with the organ on either
// side, oriented outward from it), split where the organ touches itself (split_organ_umbrellas;
// needs the complex's tetrahedra, without them nothing is split).
std::vector<OrganSurface> organ_surfaces(const TetMesh& complex_nodes,
                                         const std::vector<LabelledFacet>& facets,
                                         const segmentation::OrganTable& organs);

// Polygon_mesh_processing checks (CGAL). The surfaces are faces of one tetrahedral complex, so
// they are closed 2-cycles whose faces never cross; where an organ touches itself along an edge
// or at a vertex (an adipose layer closing around another organ), the triangle set is not a
// manifold as given. The check then splits those edges and vertices (keeping the orientation,
// PMP::duplicate_non_manifold_edges_in_polygon_soup) and checks the repaired surface; faces that
// meet only at such a split place touch, they do not cross, and are counted apart.
struct SurfaceCheck {
  bool manifold = false;             // an oriented 2-manifold triangle set as given
  long long non_manifold_vertices = 0;  // points the repair had to duplicate
  bool closed = false;               // after the repair
  bool self_intersecting = true;     // faces that cross (not merely touch at a split place)
  long long touching_face_pairs = 0;  // face pairs that meet only at a split place
  bool outward_oriented = false;
  long long components = 0;
  double enclosed_volume_mm3 = 0;
};
SurfaceCheck check_surface(const OrganSurface& surface);

struct SurfaceSettings {
  double target_mean_edge_mm = 4.5;
  double edge_tolerance = 0.05;  // relative, on every organ's own mean edge
  double facet_distance_mm = 1.0;
  double facet_angle_deg = 30.0;
  unsigned seed = 1;
  int max_iterations = 5;
  // Organs of 10 cm^3 and more must enclose their voxel volume within this (relative): a try that
  // loses more counts the organ unsound, and its facet distance is tightened, not relaxed.
  double volume_tolerance = 0.05;
  // Called with one line after every meshing try (what was tried, what it gave, how long), and
  // every 5 s while a meshing runs, then from a watcher thread (std::cout is redirected while
  // CGAL runs: write with C stdio, as the stage does).
  std::function<void(const std::string&)> progress;
};

// One meshing try: the facet size each organ was given and the mean edge it got.
struct SurfaceIteration {
  std::map<int, double> facet_size_mm;      // organ id -> CGAL facet size
  std::map<int, double> facet_distance_mm;  // organ id -> own facet distance (absent: thin-organ rule)
  std::map<int, double> mean_edge_mm;   // organ id -> mean edge of its surface
  int sound_organs = 0;     // closed (after splitting where it touches itself), no crossing faces,
                            // volume within volume_tolerance
  int manifold_organs = 0;  // of those, manifold as given (nothing to split)
  double worst_edge_error = 0;          // max over organs of |mean / target - 1|
  double seconds = 0;
};

struct SurfaceMeshResult {
  VolumeMeshResult complex;  // nodes + boundary facets (cells are not needed by users)
  std::vector<OrganSurface> surfaces;
  std::map<int, double> organ_facet_size_mm;      // the sizes of the try that was kept
  std::map<int, double> organ_facet_distance_mm;  // and its facet distances
  std::vector<SurfaceIteration> iterations;
  int kept_iteration = -1;
  double seconds = 0;
};

// Meshes the boundary complex, giving every organ its own CGAL facet size (a patch between two
// organs takes the geometric mean of theirs) and facet distance (a patch takes the tighter),
// correcting each organ's size by f = target / its mean edge and its distance by f^2 (where the
// distance bounds the edges, on curved or thin organs, an edge grows like its square root) until
// every organ's mean edge is within edge_tolerance of target_mean_edge_mm (or max_iterations,
// then a few slightly different sizes if a surface came out pinched). Keeps the try with the
// most sound organs, then the most manifold ones, then the smallest worst edge error.
SurfaceMeshResult mesh_organ_surfaces(const segmentation::LabelImage& labels, const segmentation::OrganTable& organs,
                                      const SurfaceSettings& settings, const std::string& source);

// Writers (atomic). STL: binary, header names the organ and SPACE=RAS. PLY: ASCII.
void write_surface_stl(const std::filesystem::path& path, const OrganSurface& surface);
void write_surface_ply(const std::filesystem::path& path, const OrganSurface& surface);
// All organ surfaces in one VTK XML PolyData file with cell data "organ" and "neighbour_organ".
void write_surfaces_vtp(const std::filesystem::path& path, const std::vector<OrganSurface>& surfaces);
// Reads back a binary STL's triangles (for tests and peers). InputError on a bad file.
std::vector<std::array<Eigen::Vector3d, 3>> read_stl_triangles(const std::filesystem::path& path,
                                                               std::string* header = nullptr);

}  // namespace prostasim::meshing
