#pragma once
// Test-only scenario models built from box meshes (the needle tests' clamped block).
#include <cmath>
#include <string>

#include "fem_test_meshes.hpp"
#include "prostasim/meshing/box_mesh.hpp"
#include "prostasim/scenario/scenario_config.hpp"
#include "prostasim/scenario/scenario_model.hpp"

namespace prostasim::testing {

// The needle tests' block: x, y in [-half_width, half_width], z in [0, depth] (mm), one soft
// organ (id 1, E = 30 kPa, nu = 0.45), clamped on its four sides and the far face z = depth; the
// needle enters the free face z = 0.
inline scenario::ScenarioModel clamped_needle_block(double half_width_mm, double depth_mm, int n_xy, int n_z,
                                          const std::string& source) {
  scenario::ScenarioModel m;
  meshing::BoxMeshOptions o;
  o.origin_mm = {-half_width_mm, -half_width_mm, 0.0};
  o.size_mm = {2.0 * half_width_mm, 2.0 * half_width_mm, depth_mm};
  o.nx = n_xy;
  o.ny = n_xy;
  o.nz = n_z;
  m.mesh = meshing::make_box_tet_mesh(o);
  m.materials[1] = make_material(30.0, 0.45);
  for (int n = 0; n < static_cast<int>(m.mesh.nodes.size()); ++n) {
    const Eigen::Vector3d& x = m.mesh.nodes[n];
    if (std::abs(std::abs(x.x()) - half_width_mm) < 1e-9 || std::abs(std::abs(x.y()) - half_width_mm) < 1e-9 ||
        std::abs(x.z() - depth_mm) < 1e-9)
      m.fixed_nodes.push_back(n);
  }
  m.source = source;
  return m;
}

// The indentation of make_lumen_box_model()'s box: a 2.5 mm guide along the faceted lumen (radius
// 6 mm at (20, 13)), its tip 24 mm along, pressing +y toward the "prostate" at 0.5 mm/s; a tight
// Gauss-Seidel. Callers set the rest (mode, hold, surface subdivision, steps).
inline scenario::ScenarioSettings lumen_box_guide_push(double travel_mm) {
  scenario::ScenarioSettings s;
  s.guide.radius_mm = 2.5;
  s.guide.length_mm = 30.0;
  s.guide.axis_point_mm = {20.0, 13.0, 0.0};
  s.guide.axis_direction = {0, 0, 1};
  s.guide.tip_along_axis_mm = 24.0;
  s.guide.travel_direction = {0, 1, 0};
  s.guide.distance_mm = travel_mm;
  s.guide.speed_mm_s = 0.5;
  s.gauss_seidel.tolerance = 1e-9;
  s.gauss_seidel.max_iterations = 5000;
  return s;
}

}  // namespace prostasim::testing
