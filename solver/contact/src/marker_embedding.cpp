#include "prostasim/contact/marker_embedding.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include <Eigen/Dense>
#include <fmt/format.h>

#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::contact {
namespace {

// Closest point of triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5).
Eigen::Vector3d closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                          const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

std::array<Eigen::Vector3d, 4> corners_of(const meshing::TetMesh& mesh, int t) {
  const auto& tet = mesh.tets[t];
  return {mesh.nodes[tet[0]], mesh.nodes[tet[1]], mesh.nodes[tet[2]], mesh.nodes[tet[3]]};
}

}  // namespace

Eigen::Vector3d EmbeddedPoint::interpolate(const Eigen::VectorXd& u) const {
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  for (int a = 0; a < 4; ++a) out += weights[a] * u.segment<3>(3 * nodes[a]);
  return out;
}

std::array<double, 4> barycentric_coordinates(const std::array<Eigen::Vector3d, 4>& x,
                                              const Eigen::Vector3d& p) {
  Eigen::Matrix3d D;
  D << x[1] - x[0], x[2] - x[0], x[3] - x[0];
  const Eigen::Vector3d w = D.partialPivLu().solve(p - x[0]);
  return {1.0 - w.sum(), w[0], w[1], w[2]};
}

TetLocator::TetLocator(const meshing::TetMesh& mesh, std::vector<int> tets) : mesh_(&mesh), tets_(std::move(tets)) {
  if (tets_.empty())
    for (std::size_t t = 0; t < mesh.tets.size(); ++t) tets_.push_back(static_cast<int>(t));
  PROSTASIM_CHECK(!tets_.empty(), pipeline::InputError, "the mesh has no tetrahedra to embed points in");
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max());
  Eigen::Vector3d hi = -lo;
  double edge_sum = 0.0;
  for (int t : tets_) {
    const auto c = corners_of(mesh, t);
    for (const auto& x : c) {
      lo = lo.cwiseMin(x);
      hi = hi.cwiseMax(x);
    }
    edge_sum += (c[1] - c[0]).norm();
  }
  // Cells about two mean edges wide: a handful of tetrahedra per cell.
  const double h = std::max(2.0 * edge_sum / tets_.size(), 1e-6);
  origin_ = lo;
  for (int a = 0; a < 3; ++a) {
    dims_[a] = std::max(1, std::min(512, static_cast<int>(std::ceil((hi[a] - lo[a]) / h))));
    cell_size_[a] = std::max((hi[a] - lo[a]) / dims_[a], 1e-9);
  }
  const int cells = dims_.prod();
  std::vector<int> count(static_cast<std::size_t>(cells) + 1, 0);
  std::vector<int> scratch;
  std::vector<std::vector<int>> per_tet(tets_.size());
  for (std::size_t k = 0; k < tets_.size(); ++k) {
    const auto c = corners_of(mesh, tets_[k]);
    Eigen::Vector3d tlo = c[0], thi = c[0];
    for (const auto& x : c) {
      tlo = tlo.cwiseMin(x);
      thi = thi.cwiseMax(x);
    }
    cells_overlapping(tlo, thi, per_tet[k]);
    for (int cell : per_tet[k]) ++count[cell + 1];
  }
  for (int c = 0; c < cells; ++c) count[c + 1] += count[c];
  cell_start_ = count;
  tet_index_.resize(static_cast<std::size_t>(count.back()));
  std::vector<int> fill(count.begin(), count.end() - 1);
  for (std::size_t k = 0; k < tets_.size(); ++k)
    for (int cell : per_tet[k]) tet_index_[fill[cell]++] = static_cast<int>(k);
}

void TetLocator::cells_overlapping(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                                   std::vector<int>& cells) const {
  cells.clear();
  Eigen::Vector3i a, b;
  for (int d = 0; d < 3; ++d) {
    a[d] = std::clamp(static_cast<int>(std::floor((lo[d] - origin_[d]) / cell_size_[d])), 0, dims_[d] - 1);
    b[d] = std::clamp(static_cast<int>(std::floor((hi[d] - origin_[d]) / cell_size_[d])), 0, dims_[d] - 1);
  }
  for (int k = a[2]; k <= b[2]; ++k)
    for (int j = a[1]; j <= b[1]; ++j)
      for (int i = a[0]; i <= b[0]; ++i) cells.push_back(i + dims_[0] * (j + dims_[1] * k));
}

std::optional<EmbeddedPoint> TetLocator::locate(const Eigen::Vector3d& x, double tolerance_mm) const {
  std::vector<int> cells;
  const Eigen::Vector3d pad = Eigen::Vector3d::Constant(std::max(tolerance_mm, 0.0));
  cells_overlapping(x - pad, x + pad, cells);
  std::set<int> seen;
  std::optional<EmbeddedPoint> best;
  double best_distance = std::numeric_limits<double>::max();
  for (int cell : cells)
    for (int i = cell_start_[cell]; i < cell_start_[cell + 1]; ++i) {
      const int k = tet_index_[i];
      if (!seen.insert(k).second) continue;
      const int t = tets_[k];
      const auto c = corners_of(*mesh_, t);
      auto w = barycentric_coordinates(c, x);
      const double lowest = *std::min_element(w.begin(), w.end());
      double distance = 0.0;
      Eigen::Vector3d embedded = x;
      if (lowest < -1e-10) {
        // Outside: the nearest point is on a face.
        static const int faces[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
        distance = std::numeric_limits<double>::max();
        for (const auto& f : faces) {
          const Eigen::Vector3d q = closest_point_on_triangle(x, c[f[0]], c[f[1]], c[f[2]]);
          const double d = (q - x).norm();
          if (d < distance) {
            distance = d;
            embedded = q;
          }
        }
        if (distance > tolerance_mm) continue;
        w = barycentric_coordinates(c, embedded);
        double sum = 0.0;
        for (double& v : w) sum += (v = std::max(v, 0.0));
        for (double& v : w) v /= sum;
      }
      if (distance < best_distance) {
        best_distance = distance;
        EmbeddedPoint p;
        p.tet = t;
        p.nodes = mesh_->tets[t];
        p.weights = w;
        p.projection_distance_mm = distance;
        p.embedded_position_mm = embedded;
        best = p;
        if (distance == 0.0) return best;
      }
    }
  return best;
}

std::vector<MarkerDefinition> read_marker_definitions(const std::filesystem::path& path) {
  const pipeline::CsvTable table = pipeline::CsvTable::read(path);
  table.require_columns({"marker", "x_mm", "y_mm", "z_mm"});
  std::vector<MarkerDefinition> out;
  std::set<int> ids;
  for (std::size_t r = 0; r < table.row_count(); ++r) {
    MarkerDefinition m;
    m.id = static_cast<int>(table.integer(r, "marker"));
    m.position_mm = {table.number(r, "x_mm"), table.number(r, "y_mm"), table.number(r, "z_mm")};
    PROSTASIM_CHECK(ids.insert(m.id).second, pipeline::InputError,
                    fmt::format("{}: marker {} appears twice", path.string(), m.id));
    out.push_back(m);
  }
  PROSTASIM_CHECK(!out.empty(), pipeline::InputError, fmt::format("{}: no markers", path.string()));
  return out;
}

std::vector<EmbeddedMarker> embed_markers(const meshing::TetMesh& mesh, const std::vector<MarkerDefinition>& markers,
                                          double tolerance_mm, const std::string& source) {
  const TetLocator locator(mesh);
  std::vector<EmbeddedMarker> out;
  for (const auto& m : markers) {
    auto p = locator.locate(m.position_mm, tolerance_mm);
    if (!p) {
      // Say how far it is, to tell a wrong frame from a marker just off the surface.
      const auto far = locator.locate(m.position_mm, 1e6);
      throw pipeline::InputError(fmt::format(
          "{}: marker {} at ({:.3f}, {:.3f}, {:.3f}) mm lies outside the mesh ({} beyond the "
          "{} mm projection tolerance)",
          source, m.id, m.position_mm.x(), m.position_mm.y(), m.position_mm.z(),
          far ? fmt::format("{:.3f} mm from the nearest tetrahedron,", far->projection_distance_mm)
              : std::string("far"),
          tolerance_mm));
    }
    out.push_back({m, *p});
  }
  return out;
}

}  // namespace prostasim::contact
