#pragma once
// Points carried by the tissue: markers (and later needle path points) embedded in their
// tetrahedron by barycentric coordinates, so their displacement is sum_a w_a u(node_a).
// A bucket grid over tetrahedron bounding boxes finds the containing element.
#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "prostasim/meshing/tet_mesh.hpp"

namespace prostasim::contact {

struct EmbeddedPoint {
  int tet = -1;
  std::array<int, 4> nodes{};
  std::array<double, 4> weights{};  // barycentric, non-negative, sum 1
  // Distance from the requested point to the embedded one: 0 inside a tetrahedron; > 0 when the
  // point lay outside the mesh and was projected onto the nearest tetrahedron.
  double projection_distance_mm = 0.0;
  Eigen::Vector3d embedded_position_mm = Eigen::Vector3d::Zero();

  Eigen::Vector3d interpolate(const Eigen::VectorXd& full_displacement) const;
};

// Barycentric coordinates of x in the tetrahedron (x0..x3): x = sum w_a x_a.
std::array<double, 4> barycentric_coordinates(const std::array<Eigen::Vector3d, 4>& corners,
                                              const Eigen::Vector3d& x);

class TetLocator {
 public:
  // tets: the elements to search (empty = all).
  explicit TetLocator(const meshing::TetMesh& mesh, std::vector<int> tets = {});
  // The containing tetrahedron (barycentric >= -1e-10), else the nearest one within
  // tolerance_mm (projected onto it); nullopt beyond.
  std::optional<EmbeddedPoint> locate(const Eigen::Vector3d& x, double tolerance_mm) const;

 private:
  void cells_overlapping(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                         std::vector<int>& cells) const;

  const meshing::TetMesh* mesh_;
  std::vector<int> tets_;
  Eigen::Vector3d origin_;
  Eigen::Vector3d cell_size_;
  Eigen::Vector3i dims_;
  std::vector<int> cell_start_;  // CSR buckets: tets of cell c in tet_index_[start[c], start[c+1])
  std::vector<int> tet_index_;
};

// Marker positions (the phantom's markers.csv or a user's file).
struct MarkerDefinition {
  int id = 0;
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();
};

// Columns marker, x_mm, y_mm, z_mm (others ignored). InputError naming the file on missing
// columns, bad numbers or duplicate ids.
std::vector<MarkerDefinition> read_marker_definitions(const std::filesystem::path& path);

struct EmbeddedMarker {
  MarkerDefinition marker;
  EmbeddedPoint point;
};

// InputError naming the marker (and its distance to the mesh) when one lies farther than
// tolerance_mm outside every tetrahedron.
std::vector<EmbeddedMarker> embed_markers(const meshing::TetMesh& mesh, const std::vector<MarkerDefinition>& markers,
                                          double tolerance_mm, const std::string& source);

}  // namespace prostasim::contact
