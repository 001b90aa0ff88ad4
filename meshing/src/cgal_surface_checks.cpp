// Polygon_mesh_processing checks of one organ surface (the only PMP translation unit).
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/connected_components.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup_extension.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/helpers.h>

#include "prostasim/meshing/organ_surfaces.hpp"

namespace prostasim::meshing {
namespace {
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
namespace PMP = CGAL::Polygon_mesh_processing;
}  // namespace

long long split_non_manifold_edges(std::vector<Eigen::Vector3d>& vertices,
                                   std::vector<std::array<int, 3>>& triangles) {
  std::vector<std::vector<std::size_t>> polygons;
  polygons.reserve(triangles.size());
  for (const auto& t : triangles) polygons.push_back({std::size_t(t[0]), std::size_t(t[1]), std::size_t(t[2])});
  if (polygons.empty() || PMP::is_polygon_soup_a_polygon_mesh(polygons)) return 0;
  std::vector<Point> points;
  points.reserve(vertices.size());
  for (const auto& v : vertices) points.emplace_back(v.x(), v.y(), v.z());
  const std::size_t before = points.size();
  PMP::duplicate_non_manifold_edges_in_polygon_soup(points, polygons);
  for (std::size_t i = before; i < points.size(); ++i)
    vertices.emplace_back(CGAL::to_double(points[i].x()), CGAL::to_double(points[i].y()),
                          CGAL::to_double(points[i].z()));
  for (std::size_t f = 0; f < triangles.size(); ++f)
    for (int k = 0; k < 3; ++k) triangles[f][k] = static_cast<int>(polygons[f][k]);
  return static_cast<long long>(points.size() - before);
}

SurfaceCheck check_surface(const OrganSurface& surface) {
  SurfaceCheck check;
  std::vector<Point> points;
  points.reserve(surface.vertices.size());
  for (const auto& v : surface.vertices) points.emplace_back(v.x(), v.y(), v.z());
  std::vector<std::vector<std::size_t>> polygons;
  polygons.reserve(surface.triangles.size());
  for (const auto& t : surface.triangles)
    polygons.push_back({std::size_t(t[0]), std::size_t(t[1]), std::size_t(t[2])});
  if (polygons.empty()) return check;

  // The cut already gave each fan of faces where the organ touches itself its own point
  // (split_organ_umbrellas): manifold as given means nothing had to be split there either.
  const bool soup_manifold = PMP::is_polygon_soup_a_polygon_mesh(polygons);
  check.manifold = soup_manifold && surface.points_added == 0;
  check.non_manifold_vertices = surface.points_added;
  const std::size_t before = points.size();
  if (!soup_manifold) {
    // Split non-manifold edges and vertices into umbrellas, keeping our (outward) orientation.
    PMP::duplicate_non_manifold_edges_in_polygon_soup(points, polygons);
    // Whatever that left (it should leave nothing): CGAL's general orienter.
    if (!PMP::is_polygon_soup_a_polygon_mesh(polygons)) PMP::orient_polygon_soup(points, polygons);
    check.non_manifold_vertices += static_cast<long long>(points.size() - before);
  }
  Mesh mesh;
  PMP::polygon_soup_to_polygon_mesh(points, polygons, mesh);
  check.closed = CGAL::is_closed(mesh);
  std::vector<std::pair<Mesh::Face_index, Mesh::Face_index>> pairs;
  PMP::self_intersections(mesh, std::back_inserter(pairs));
  // Two faces that share a point position (a split vertex) touch there; anything else crosses.
  auto shares_a_point = [&](Mesh::Face_index a, Mesh::Face_index b) {
    for (const auto va : CGAL::vertices_around_face(mesh.halfedge(a), mesh))
      for (const auto vb : CGAL::vertices_around_face(mesh.halfedge(b), mesh))
        if (mesh.point(va) == mesh.point(vb)) return true;
    return false;
  };
  long long crossing = 0;
  for (const auto& [a, b] : pairs) (shares_a_point(a, b) ? check.touching_face_pairs : crossing) += 1;
  check.self_intersecting = crossing > 0;
  auto component_map = mesh.add_property_map<Mesh::Face_index, std::size_t>("f:cc", 0).first;
  check.components = static_cast<long long>(PMP::connected_components(mesh, component_map));
  if (check.closed) {
    check.outward_oriented = PMP::is_outward_oriented(mesh);
    check.enclosed_volume_mm3 = CGAL::to_double(PMP::volume(mesh));
  }
  return check;
}

}  // namespace prostasim::meshing
