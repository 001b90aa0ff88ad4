// The curves where three labels meet, traced from a labelled voxel array, against where they are
// known to be.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

// A private header of the meshing library (the curves only matter to its CGAL mesher).
#include "../../meshing/src/junction_curves.hpp"

namespace prostasim::meshing::detail {
namespace {

// 20^3 voxels of `spacing`: label 1 where i < 10; for i >= 10, label 2 where j < 10, else 3.
LabelledVoxels three_blocks(std::array<double, 3> spacing) {
  LabelledVoxels v;
  v.dims = {20, 20, 20};
  v.spacing_mm = spacing;
  v.labels.resize(20 * 20 * 20);
  for (int k = 0; k < 20; ++k)
    for (int j = 0; j < 20; ++j)
      for (int i = 0; i < 20; ++i) v.labels[i + 20 * (j + 20 * k)] = i < 10 ? 1 : (j < 10 ? 2 : 3);
  return v;
}

// Labels of the voxels within one voxel of a point (the 4x4x4 around it; outside the array: 0,
// as the mesher pads it). Why one voxel, not the 2x2x2 around it: smoothing rounds a curve's
// right-angle turns (where it follows an organ's edge on the box) by up to about half a voxel.
std::set<int> labels_around(const LabelledVoxels& v, const std::array<double, 3>& x) {
  std::set<int> out;
  std::array<long, 3> base{};
  for (int a = 0; a < 3; ++a) base[a] = long(std::floor(x[a] / v.spacing_mm[a] + 1e-9));
  for (long dk = -1; dk <= 2; ++dk)
    for (long dj = -1; dj <= 2; ++dj)
      for (long di = -1; di <= 2; ++di) {
        const std::array<long, 3> ijk{base[0] + di, base[1] + dj, base[2] + dk};
        const bool in = std::all_of(ijk.begin(), ijk.end(), [](long c) { return c >= 0 && c < 20; });
        out.insert(in ? v.labels[ijk[0] + 20 * (ijk[1] + 20 * ijk[2])] : 0);
      }
  return out;
}

TEST(JunctionCurves, TheLineWhereThreeBlocksMeetRunsBetweenTheirVoxelCentres) {
  for (const std::array<double, 3> s : {std::array<double, 3>{1, 1, 1}, {0.8, 1.5, 3.0}}) {
    const LabelledVoxels v = three_blocks(s);
    const auto curves = junction_polylines(v, 2.0);
    ASSERT_FALSE(curves.empty());
    // Labels 1, 2 and 3 meet on x = 9.5 sx, y = 9.5 sy (half-way between voxel centres 9 and 10),
    // from the padding below k = 0 to the padding above k = 19.
    int on_line = 0;
    for (const auto& c : curves) {
      const bool vertical = std::all_of(c.begin(), c.end(), [&](const auto& x) {
        return std::abs(x[0] - 9.5 * s[0]) < 1e-9 && std::abs(x[1] - 9.5 * s[1]) < 1e-9;
      });
      if (!vertical) continue;
      ++on_line;
      const auto [lo, hi] = std::minmax_element(c.begin(), c.end(), [](const auto& a, const auto& b) { return a[2] < b[2]; });
      EXPECT_NEAR((*lo)[2], -0.5 * s[2], 1e-9);
      EXPECT_NEAR((*hi)[2], 19.5 * s[2], 1e-9);
    }
    EXPECT_EQ(on_line, 1);
    // Every point of every curve has three or more labels around it (the outside counts as one):
    // the curves where a boundary between two blocks meets the outside are there too.
    double length = 0;
    for (const auto& c : curves)
      for (std::size_t i = 0; i < c.size(); ++i) {
        EXPECT_GE(labels_around(v, c[i]).size(), 3u) << c[i][0] << " " << c[i][1] << " " << c[i][2];
        if (i > 0) length += std::hypot(c[i][0] - c[i - 1][0], c[i][1] - c[i - 1][1], c[i][2] - c[i - 1][2]);
      }
    // The vertical line (20 sz) and the 1|2, 1|3, 2|3 boundaries on the 6 box faces: 1|2 and 1|3
    // on the z faces (10 sy each, twice), 2|3 on the z faces (10 sx, twice), 1|x on the y faces
    // (20 sz, twice), 2|3 on the x face at i = 19 (20 sz): 20 sz + 4*10 sy + 2*10 sx + 2*20 sz +
    // 20 sz, within the contraction of short pieces at the corners.
    const double expected = 80 * s[2] + 40 * s[1] + 20 * s[0];
    EXPECT_NEAR(length, expected, 0.1 * expected);
  }
}

TEST(JunctionCurves, TwoLabelsMeetOnNoCurveExceptWhereTheyTouchTheOutside) {
  LabelledVoxels v = three_blocks({1, 1, 1});
  for (auto& l : v.labels) l = l == 3 ? 2 : l;
  for (const auto& c : junction_polylines(v, 2.0))
    for (const auto& x : c) {
      const auto around = labels_around(v, x);
      EXPECT_TRUE(around.count(0)) << x[0] << " " << x[1] << " " << x[2];
    }
  // One label alone: no curve at all (its boundary with the outside is a surface).
  for (auto& l : v.labels) l = 1;
  EXPECT_TRUE(junction_polylines(v, 2.0).empty());
}

}  // namespace
}  // namespace prostasim::meshing::detail
