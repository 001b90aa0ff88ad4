#pragma once
// Test-only guide shapes: the unit capsule the guide tests measure against.
#include <Eigen/Core>

#include "prostasim/contact/guide.hpp"

namespace prostasim::testing {

// Radius 2 mm, length 10 mm, tip apex at (0, 0, 10) mm, axis +z.
inline contact::GuideGeometry unit_guide() {
  contact::GuideGeometry g;
  g.radius_mm = 2.0;
  g.length_mm = 10.0;
  g.tip_mm = Eigen::Vector3d(0, 0, 10);
  g.axis = Eigen::Vector3d(0, 0, 1);
  g.validate("test");
  return g;
}

}  // namespace prostasim::testing
