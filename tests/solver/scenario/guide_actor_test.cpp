// The guide placed against the tissue: the touch shift along the travel direction.
#include <vector>

#include <gtest/gtest.h>

#include "prostasim/contact/guide.hpp"
#include "prostasim/pipeline/errors.hpp"

#include "guide_shapes.hpp"
#include "prostasim/scenario/guide_actor.hpp"

using namespace prostasim;
using namespace prostasim::contact;
using namespace prostasim::scenario;

using prostasim::testing::unit_guide;

TEST(GuidePlacement, TouchAdvancesToTheFirstPointAndRefusesAStartInside) {
  const GuideGeometry g = unit_guide();
  std::vector<SurfacePoint> points(2);
  points[0].position_mm = {0, 5, 5};   // 3 mm in front (travel +y)
  points[1].position_mm = {0, -6, 5};  // 4 mm behind
  const double shift = touch_shift_mm(g, {0, 1, 0}, points, 0.0, 20.0, 0.05);
  EXPECT_NEAR(shift, 3.0, 1e-9);
  points[1].position_mm = {0, -1, 5};  // inside the guide
  EXPECT_THROW(touch_shift_mm(g, {0, 1, 0}, points, 0.0, 20.0, 0.05), pipeline::InputError);
}
