#include "prostasim/meshing/volume_mesher.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <fmt/format.h>

#include "cgal_labelled_mesher.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/stage.hpp"

namespace prostasim {
namespace {

std::array<double, 3> column_norms(const ImageGeometry& g) {
  const Eigen::Matrix3d a = g.voxel_to_world.topLeftCorner<3, 3>();
  // Why snap to 1e-6 mm: a rotated affine carries float noise in its column norms, and the mesher
  // would turn 2.0000000000000004 mm into a different mesh than 2 mm.
  auto snap = [](double v) { return std::round(v * 1e6) / 1e6; };
  return {snap(a.col(0).norm()), snap(a.col(1).norm()), snap(a.col(2).norm())};
}

detail::LabelledVoxels to_cgal_voxels(const LabelImage& labels) {
  detail::LabelledVoxels v;
  v.dims = labels.geometry.dims;
  v.spacing_mm = column_norms(labels.geometry);
  v.labels.resize(labels.voxels.size());
  for (std::size_t i = 0; i < labels.voxels.size(); ++i)
    v.labels[i] = static_cast<std::uint8_t>(labels.voxels[i]);
  return v;
}

struct DomainExtent {
  double smallest_side_mm = 0;
  double volume_mm3 = 0;
};

DomainExtent labelled_extent(const LabelImage& labels) {
  const auto& g = labels.geometry;
  const auto s = column_norms(g);
  std::array<std::int64_t, 3> lo{g.dims[0], g.dims[1], g.dims[2]}, hi{-1, -1, -1};
  std::int64_t count = 0;
  for (std::int64_t k = 0; k < g.dims[2]; ++k)
    for (std::int64_t j = 0; j < g.dims[1]; ++j)
      for (std::int64_t i = 0; i < g.dims[0]; ++i) {
        if (labels.voxels[g.index(i, j, k)] == 0) continue;
        ++count;
        const std::array<std::int64_t, 3> ijk{i, j, k};
        for (int a = 0; a < 3; ++a) {
          lo[a] = std::min(lo[a], ijk[a]);
          hi[a] = std::max(hi[a], ijk[a]);
        }
      }
  DomainExtent e;
  if (count == 0) return e;
  e.smallest_side_mm = std::numeric_limits<double>::max();
  for (int a = 0; a < 3; ++a)
    e.smallest_side_mm = std::min(e.smallest_side_mm, double(hi[a] - lo[a] + 1) * s[a]);
  e.volume_mm3 = double(count) * g.voxel_volume_mm3();
  return e;
}

std::map<int, double> organ_voxel_volumes(const LabelImage& labels) {
  std::map<int, std::int64_t> counts;
  for (const auto v : labels.voxels)
    if (v != 0) ++counts[v];
  std::map<int, double> volumes;
  for (const auto& [id, n] : counts) volumes[id] = double(n) * labels.geometry.voxel_volume_mm3();
  return volumes;
}

// Volume over voxel-face area per organ (half a typical thickness; a sphere of radius r: ~r/4.5).
std::map<int, double> organ_volume_to_area_mm(const LabelImage& labels) {
  const auto& g = labels.geometry;
  const auto s = column_norms(g);
  const double face_area[3] = {s[1] * s[2], s[0] * s[2], s[0] * s[1]};
  std::map<int, double> volume, area;
  for (std::int64_t k = 0; k < g.dims[2]; ++k)
    for (std::int64_t j = 0; j < g.dims[1]; ++j)
      for (std::int64_t i = 0; i < g.dims[0]; ++i) {
        const int label = labels.at(i, j, k);
        if (label == 0) continue;
        volume[label] += s[0] * s[1] * s[2];
        const std::int64_t ijk[3] = {i, j, k};
        for (int axis = 0; axis < 3; ++axis)
          for (int step : {-1, 1}) {
            std::int64_t n[3] = {i, j, k};
            n[axis] += step;
            const bool outside = n[axis] < 0 || n[axis] >= g.dims[axis];
            if (outside || labels.at(n[0], n[1], n[2]) != label) area[label] += face_area[axis];
            (void)ijk;
          }
      }
  std::map<int, double> ratio;
  for (const auto& [label, v] : volume) ratio[label] = area[label] > 0 ? v / area[label] : 0.0;
  return ratio;
}

detail::CgalRunParameters run_parameters(const MeshCriteria& c, double cell_size_mm,
                                         const std::map<int, double>& volume_to_area) {
  detail::CgalRunParameters p;
  p.facet_size_mm = c.facet_size_mm;
  p.facet_distance_mm = c.facet_distance_mm;
  p.facet_angle_deg = c.facet_angle_deg;
  p.cell_radius_edge_ratio = c.cell_radius_edge_ratio;
  p.cell_size_mm = cell_size_mm;
  p.label_smoothing_sigma_mm = c.label_smoothing_sigma_mm;
  if (c.thin_organ_distance_factor > 0)
    for (const auto& [organ, ratio] : volume_to_area)
      if (organ > 0 && organ < 256)
        p.organ_facet_distance_mm[organ] = std::clamp(c.thin_organ_distance_factor * ratio,
                                                      0.5 * c.facet_distance_mm, c.facet_distance_mm);
  return p;
}

// Maps the scaled-voxel-frame complex to world mm, orients tetrahedra and facets, and checks
// that every organ of the table got elements.
VolumeMeshResult to_world(const detail::RawComplex& raw, const LabelImage& labels,
                          const OrganTable& organs) {
  const auto& g = labels.geometry;
  const auto s = column_norms(g);
  const Eigen::Matrix3d a = g.voxel_to_world.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = g.voxel_to_world.topRightCorner<3, 1>();
  const Eigen::Matrix3d scaled_to_world = a * Eigen::Vector3d(1 / s[0], 1 / s[1], 1 / s[2]).asDiagonal();
  const bool mirrored = scaled_to_world.determinant() < 0;

  VolumeMeshResult out;
  TetMesh& mesh = out.mesh;
  mesh.nodes.reserve(raw.points.size());
  for (const auto& p : raw.points)
    mesh.nodes.push_back(scaled_to_world * Eigen::Vector3d(p[0], p[1], p[2]) + t);
  mesh.tets.reserve(raw.cells.size());
  for (std::size_t c = 0; c < raw.cells.size(); ++c) {
    auto tet = raw.cells[c];
    // Why: a mirroring affine turns every positively oriented cell inside out.
    if (mirrored) std::swap(tet[1], tet[2]);
    mesh.tets.push_back(tet);
    mesh.tet_organ.push_back(raw.cell_subdomain[c]);
  }
  for (const auto& organ : organs.organs()) mesh.organ_names[organ.id] = organ.name;

  // The boundary complex is derived from the cells themselves (faces between tetrahedra of two
  // organs, or with one tetrahedron), so every facet carries exactly the pair of its two sides.
  // CGAL's restricted-Delaunay facets can disagree with the cells' subdomains on a few faces;
  // those are counted in patch_mismatches.
  struct FaceSide {
    int tet = -1;
    int opposite = -1;
  };
  std::map<std::array<int, 3>, std::array<FaceSide, 2>> faces;
  for (std::size_t c = 0; c < mesh.tets.size(); ++c) {
    const auto& tet = mesh.tets[c];
    for (int i = 0; i < 4; ++i) {
      std::array<int, 3> key{tet[(i + 1) % 4], tet[(i + 2) % 4], tet[(i + 3) % 4]};
      std::sort(key.begin(), key.end());
      auto& sides = faces[key];
      (sides[0].tet < 0 ? sides[0] : sides[1]) = FaceSide{static_cast<int>(c), tet[i]};
    }
  }
  const Eigen::Matrix4d world_to_voxel = g.voxel_to_world.inverse();
  const double box_tolerance = 1.0;  // voxels: the padded boundary sits half a voxel outside
  std::map<std::array<int, 3>, std::array<int, 2>> derived_pairs;
  for (const auto& [key, sides] : faces) {
    const int organ0 = mesh.tet_organ[sides[0].tet];
    const int organ1 = sides[1].tet >= 0 ? mesh.tet_organ[sides[1].tet] : 0;
    if (organ0 == organ1) continue;
    // Inside: the organ of a domain-boundary face, else the smaller organ id of an interface.
    const bool first_inside = organ1 == 0 || organ0 < organ1;
    const FaceSide& inside = first_inside ? sides[0] : sides[1];
    LabelledFacet lf;
    lf.nodes = key;
    lf.inside_organ = first_inside ? organ0 : organ1;
    lf.outside_organ = first_inside ? organ1 : organ0;
    const Eigen::Vector3d& p0 = mesh.nodes[key[0]];
    const Eigen::Vector3d normal = (mesh.nodes[key[1]] - p0).cross(mesh.nodes[key[2]] - p0);
    if (normal.dot(mesh.nodes[inside.opposite] - p0) > 0) std::swap(lf.nodes[1], lf.nodes[2]);
    if (lf.outside_organ == 0) {
      // On a box face: near the face plane (in voxel units) and facing along that axis, so the
      // lumen wall where it meets the box face stays lumen.
      std::array<Eigen::Vector3d, 3> v;
      for (int k = 0; k < 3; ++k) v[k] = (world_to_voxel * mesh.nodes[key[k]].homogeneous()).head<3>();
      const Eigen::Vector3d centroid = (v[0] + v[1] + v[2]) / 3.0;
      const Eigen::Vector3d normal = (v[1] - v[0]).cross(v[2] - v[0]).normalized();
      for (int axis = 0; axis < 3; ++axis) {
        const double upper = double(g.dims[axis] - 1) + 0.5;
        const bool near_face = std::abs(centroid[axis] + 0.5) < box_tolerance ||
                               std::abs(centroid[axis] - upper) < box_tolerance;
        if (near_face && std::abs(normal[axis]) > 0.7) lf.on_image_box = true;
      }
    }
    derived_pairs[key] = {std::min(organ0, organ1), std::max(organ0, organ1)};
    out.facets.push_back(lf);
  }
  for (const auto& f : raw.facets) {
    std::array<int, 3> key = f.v;
    std::sort(key.begin(), key.end());
    const auto it = derived_pairs.find(key);
    const std::array<int, 2> patch{std::min(f.patch[0], f.patch[1]), std::max(f.patch[0], f.patch[1])};
    if (it == derived_pairs.end() || it->second != patch) ++out.patch_mismatches;
  }
  out.refine_seconds = raw.refine_seconds;
  out.lloyd_seconds = raw.lloyd_seconds;
  out.odt_seconds = raw.odt_seconds;
  out.perturb_seconds = raw.perturb_seconds;
  out.exude_seconds = raw.exude_seconds;
  out.organ_voxel_volume_mm3 = organ_voxel_volumes(labels);
  return out;
}

void require_every_organ_meshed(const VolumeMeshResult& result, const OrganTable& organs,
                                const MeshCriteria& c, const std::string& source,
                                bool need_tets) {
  std::map<int, long long> tets, facets;
  std::map<int, double> volume;
  for (std::size_t t = 0; t < result.mesh.tets.size(); ++t) {
    const auto& tet = result.mesh.tets[t];
    const auto& n = result.mesh.nodes;
    ++tets[result.mesh.tet_organ[t]];
    volume[result.mesh.tet_organ[t]] +=
        (n[tet[1]] - n[tet[0]]).dot((n[tet[2]] - n[tet[0]]).cross(n[tet[3]] - n[tet[0]])) / 6.0;
  }
  for (const auto& f : result.facets) ++facets[f.inside_organ], ++facets[f.outside_organ];
  for (const auto& organ : organs.organs()) {
    const long long n = need_tets ? tets[organ.id] : facets[organ.id];
    const auto it = result.organ_voxel_volume_mm3.find(organ.id);
    const double voxel_cm3 = it == result.organ_voxel_volume_mm3.end() ? 0.0 : it->second / 1000.0;
    if (n > 0 && need_tets && voxel_cm3 > 0) {
      // An organ thinner than the sizes comes out as a few tetrahedra of the wrong volume.
      const double error = volume[organ.id] / 1000.0 / voxel_cm3 - 1;
      PROSTASIM_CHECK(std::abs(error) <= 0.5, InputError,
                      fmt::format("{}: organ '{}' (id {}) is too small or thin for facet_size_mm "
                                  "{} / facet_distance_mm {}: its {} tetrahedra hold {:.2f} cm^3 "
                                  "against {:.2f} cm^3 of voxels; lower the sizes or clean the "
                                  "label map", source, organ.name, organ.id, c.facet_size_mm,
                                  c.facet_distance_mm, n, volume[organ.id] / 1000.0, voxel_cm3));
    }
    if (n > 0) continue;
    throw InputError(fmt::format(
        "{}: organ '{}' (id {}, {:.2f} cm^3 of voxels) got no {} : too small or thin for "
        "facet_size_mm {} / facet_distance_mm {}; lower the sizes or clean the label map",
        source, organ.name, organ.id, voxel_cm3, need_tets ? "tetrahedra" : "surface triangles",
        c.facet_size_mm, c.facet_distance_mm));
  }
}

long long count_cells(const LabelImage& labels, const MeshCriteria& c, double cell_size,
                      unsigned seed, const detail::LabelledVoxels& voxels, double* seconds) {
  Stopwatch watch;
  auto p = run_parameters(c, cell_size, organ_volume_to_area_mm(labels));
  p.optimise = false;
  p.seed = seed;
  const auto raw = detail::mesh_labelled_voxels(voxels, p);
  (void)labels;
  *seconds = watch.seconds();
  return static_cast<long long>(raw.cells.size());
}

}  // namespace

void check_label_image_for_meshing(const LabelImage& labels, const OrganTable& organs,
                                   const MeshCriteria& c, const std::string& source) {
  const auto& g = labels.geometry;
  PROSTASIM_CHECK(g.dims[0] >= 2 && g.dims[1] >= 2 && g.dims[2] >= 2, InputError,
                  fmt::format("{}: the label map is {}x{}x{} voxels; meshing needs at least 2 "
                              "voxels along every axis", source, g.dims[0], g.dims[1], g.dims[2]));
  PROSTASIM_CHECK(static_cast<std::int64_t>(labels.voxels.size()) == g.voxel_count(), InputError,
                  fmt::format("{}: voxel array size does not match the dimensions", source));
  PROSTASIM_CHECK(std::abs(g.voxel_to_world.topLeftCorner<3, 3>().determinant()) > 1e-12,
                  InputError, fmt::format("{}: the voxel-to-world affine is singular", source));
  const auto volumes = organ_voxel_volumes(labels);
  PROSTASIM_CHECK(!volumes.empty(), InputError,
                  fmt::format("{}: the label map is empty (every voxel is 0)", source));
  for (const auto& [id, volume] : volumes) {
    PROSTASIM_CHECK(id > 0 && id <= 255, InputError,
                    fmt::format("{}: label {} is outside 1..255 (expected canonical organ ids)",
                                source, id));
    PROSTASIM_CHECK(organs.find_by_id(id) != nullptr, InputError,
                    fmt::format("{}: label {} ({:.2f} cm^3) is not an organ of the organ table",
                                source, id, volume / 1000.0));
  }
  for (const auto& organ : organs.organs())
    PROSTASIM_CHECK(volumes.count(organ.id) > 0, InputError,
                    fmt::format("{}: organ '{}' (id {}) of the organ table has no voxels (empty "
                                "label)", source, organ.name, organ.id));
  const DomainExtent extent = labelled_extent(labels);
  PROSTASIM_CHECK(c.facet_size_mm < extent.smallest_side_mm, UsageError,
                  fmt::format("facet_size_mm {} is not smaller than the labelled domain (its "
                              "smallest side is {:.1f} mm)", c.facet_size_mm,
                              extent.smallest_side_mm));
  PROSTASIM_CHECK(c.facet_distance_mm < extent.smallest_side_mm / 2, UsageError,
                  fmt::format("facet_distance_mm {} is too large for the labelled domain (its "
                              "smallest side is {:.1f} mm)", c.facet_distance_mm,
                              extent.smallest_side_mm));
  PROSTASIM_CHECK(c.cell_size_mm < extent.smallest_side_mm, UsageError,
                  fmt::format("cell_size_mm {} is not smaller than the labelled domain (its "
                              "smallest side is {:.1f} mm)", c.cell_size_mm,
                              extent.smallest_side_mm));
}

VolumeMeshResult mesh_label_image(const LabelImage& labels, const OrganTable& organs,
                                  const MeshSettings& settings, const std::string& source,
                                  bool optimise) {
  validate(settings);
  const MeshCriteria& c = settings.criteria;
  check_label_image_for_meshing(labels, organs, c, source);
  const detail::LabelledVoxels voxels = to_cgal_voxels(labels);

  std::vector<SizeTrial> trials;
  double trial_seconds = 0;
  double cell_size = c.cell_size_mm;
  if (cell_size <= 0) {
    const double target = double(c.target_tet_count);
    const double tolerance = c.target_tolerance;
    auto run_trial = [&](double h) {
      SizeTrial trial;
      trial.cell_size_mm = h;
      trial.tets = count_cells(labels, c, h, settings.seed, voxels, &trial.seconds);
      trial_seconds += trial.seconds;
      trials.push_back(trial);
      return trial.tets;
    };
    // The facet criteria alone set the fewest tetrahedra any cell size can give.
    const long long fewest = run_trial(0.0);
    PROSTASIM_CHECK(double(fewest) <= target * (1 + tolerance), UsageError,
                    fmt::format("target_tet_count {} cannot be reached: the facet criteria alone "
                                "(facet_size_mm {}, facet_distance_mm {}) give {} tetrahedra; "
                                "raise target_tet_count or facet_size_mm",
                                c.target_tet_count, c.facet_size_mm, c.facet_distance_mm, fewest));
    const DomainExtent extent = labelled_extent(labels);
    // Why 0.234: Delaunay refinement to circumradius h gives about V / (0.234 h^3) tetrahedra
    // (measured on the phantom); the secant steps below correct it.
    double h = std::cbrt(extent.volume_mm3 / (0.234 * target));
    h = std::min(h, 0.9 * extent.smallest_side_mm);
    const double smallest_spacing = *std::min_element(voxels.spacing_mm.begin(), voxels.spacing_mm.end());
    double previous_h = 0, previous_n = 0;
    double best_h = h, best_error = std::numeric_limits<double>::max();
    if (std::abs(double(fewest) / target - 1) <= tolerance / 3) {
      best_h = 0;
      best_error = std::abs(double(fewest) / target - 1);
    }
    for (int trial = 1; trial < settings.max_size_trials && best_error > tolerance / 3; ++trial) {
      const double n = double(run_trial(h));
      const double error = std::abs(n / target - 1);
      if (error < best_error) best_error = error, best_h = h;
      if (error <= tolerance / 3) break;
      double slope = -3.0;  // N ~ h^-3 while the cell size bound is active
      if (previous_h > 0 && std::abs(std::log(h / previous_h)) > 1e-6)
        slope = std::clamp(std::log(n / previous_n) / std::log(h / previous_h), -4.0, -0.5);
      previous_h = h, previous_n = n;
      double next = h * std::exp(std::log(target / n) / slope);
      next = std::clamp(next, h / 2, h * 2);
      PROSTASIM_CHECK(next >= 0.5 * smallest_spacing, UsageError,
                      fmt::format("target_tet_count {} cannot be reached: it needs a cell size "
                                  "below half a voxel ({:.2f} mm)", c.target_tet_count, next));
      h = next;
    }
    // 0.8: leave room for the few percent the optimisers add or remove.
    PROSTASIM_CHECK(best_error <= 0.8 * tolerance, UsageError,
                    fmt::format("target_tet_count {} was not reached within {:.0f}% in {} trial "
                                "meshes (closest: {:.1f}% off); set cell_size_mm instead",
                                c.target_tet_count, tolerance * 100, trials.size(),
                                best_error * 100));
    cell_size = best_h;
  }

  auto p = run_parameters(c, cell_size, organ_volume_to_area_mm(labels));
  p.optimise = optimise;
  p.optimisation = settings.optimisation;
  p.seed = settings.seed;
  const detail::RawComplex raw = detail::mesh_labelled_voxels(voxels, p);
  VolumeMeshResult result = to_world(raw, labels, organs);
  result.cell_size_mm = cell_size;
  result.trials = std::move(trials);
  result.trial_seconds = trial_seconds;
  require_every_organ_meshed(result, organs, c, source, true);
  if (c.cell_size_mm <= 0) {
    const double off = double(result.mesh.tet_count()) / double(c.target_tet_count) - 1;
    PROSTASIM_CHECK(std::abs(off) <= c.target_tolerance, UsageError,
                    fmt::format("target_tet_count {} missed: the optimised mesh has {} "
                                "tetrahedra ({:+.1f}%); set cell_size_mm instead",
                                c.target_tet_count, result.mesh.tet_count(), off * 100));
  }
  return result;
}

VolumeMeshResult mesh_label_surfaces(const LabelImage& labels, const OrganTable& organs,
                                     const MeshCriteria& criteria, unsigned seed,
                                     const std::string& source) {
  MeshSettings settings;
  settings.criteria = criteria;
  settings.criteria.cell_size_mm = 0.0;
  settings.criteria.target_tet_count = 35000;  // not used: no cell criteria here
  validate(settings);
  check_label_image_for_meshing(labels, organs, settings.criteria, source);
  auto p = run_parameters(criteria, 0.0, organ_volume_to_area_mm(labels));
  // Why a radius-edge bound without a size bound: cheap, and cells that well shaped classify the
  // boundary complex cleanly where organs meet the image border (without any cell criterion,
  // non-manifold rims appeared there).
  p.cell_radius_edge_ratio = 2.0;
  p.optimise = false;
  p.seed = seed;
  const detail::RawComplex raw = detail::mesh_labelled_voxels(to_cgal_voxels(labels), p);
  VolumeMeshResult result = to_world(raw, labels, organs);
  result.refine_seconds = raw.refine_seconds;
  require_every_organ_meshed(result, organs, criteria, source, false);
  return result;
}

}  // namespace prostasim
