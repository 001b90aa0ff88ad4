#include "prostasim/meshing/volume_mesher.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <fmt/format.h>

#include "cgal_labelled_mesher.hpp"
#include "sliver_places.hpp"
#include "prostasim/meshing/mesh_pieces.hpp"
#include "prostasim/meshing/mesh_quality.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/stage.hpp"

namespace prostasim::meshing {
namespace {

std::array<double, 3> column_norms(const segmentation::ImageGeometry& g) {
  const Eigen::Matrix3d a = g.voxel_to_world.topLeftCorner<3, 3>();
  // Why snap to 1e-6 mm: a rotated affine carries float noise in its column norms, and the mesher
  // would turn 2.0000000000000004 mm into a different mesh than 2 mm.
  auto snap = [](double v) { return std::round(v * 1e6) / 1e6; };
  return {snap(a.col(0).norm()), snap(a.col(1).norm()), snap(a.col(2).norm())};
}

detail::LabelledVoxels to_cgal_voxels(const segmentation::LabelImage& labels) {
  detail::LabelledVoxels v;
  v.dims = labels.geometry.dims;
  v.spacing_mm = column_norms(labels.geometry);
  v.labels.resize(labels.voxels.size());
  for (std::size_t i = 0; i < labels.voxels.size(); ++i)
    v.labels[i] = static_cast<std::uint8_t>(labels.voxels[i]);
  return v;
}

std::string setting_name(const std::string& field);

struct DomainExtent {
  double smallest_side_mm = 0;
  double volume_mm3 = 0;
};

DomainExtent labelled_extent(const segmentation::LabelImage& labels) {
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

std::map<int, double> organ_voxel_volumes(const segmentation::LabelImage& labels) {
  std::map<int, std::int64_t> counts;
  for (const auto v : labels.voxels)
    if (v != 0) ++counts[v];
  std::map<int, double> volumes;
  for (const auto& [id, n] : counts) volumes[id] = double(n) * labels.geometry.voxel_volume_mm3();
  return volumes;
}

// Volume over voxel-face area per organ (half a typical thickness; a sphere of radius r: ~r/4.5).
std::map<int, double> organ_volume_to_area_mm(const segmentation::LabelImage& labels) {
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

// The voxel faces between different labels (the outside and the image border included), mm^2:
// the organ boundaries the facet criteria have to cover.
double boundary_area_mm2(const segmentation::LabelImage& labels) {
  const auto& g = labels.geometry;
  const auto s = column_norms(g);
  const double face_area[3] = {s[1] * s[2], s[0] * s[2], s[0] * s[1]};
  double area = 0;
  for (std::int64_t k = 0; k < g.dims[2]; ++k)
    for (std::int64_t j = 0; j < g.dims[1]; ++j)
      for (std::int64_t i = 0; i < g.dims[0]; ++i) {
        const int label = labels.at(i, j, k);
        const std::int64_t ijk[3] = {i, j, k};
        for (int axis = 0; axis < 3; ++axis) {
          // Each face once: towards the next voxel; the first layer's lower face too.
          std::int64_t n[3] = {i, j, k};
          ++n[axis];
          const int next = n[axis] < g.dims[axis] ? labels.at(n[0], n[1], n[2]) : 0;
          if (next != label) area += face_area[axis];
          if (ijk[axis] == 0 && label != 0) area += face_area[axis];
        }
      }
  return area;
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
VolumeMeshResult to_world(const detail::RawComplex& raw, const segmentation::LabelImage& labels,
                          const segmentation::OrganTable& organs) {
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

void require_every_organ_meshed(const VolumeMeshResult& result, const segmentation::OrganTable& organs,
                                const MeshCriteria& c, const std::map<int, double>& volume_to_area,
                                const std::string& source, bool need_tets) {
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
  auto thickness = [&](int id) {
    const auto it = volume_to_area.find(id);
    return it == volume_to_area.end() ? 0.0 : 2 * it->second;
  };
  for (const auto& organ : organs.organs()) {
    const long long n = need_tets ? tets[organ.id] : facets[organ.id];
    const auto it = result.organ_voxel_volume_mm3.find(organ.id);
    const double voxel_cm3 = it == result.organ_voxel_volume_mm3.end() ? 0.0 : it->second / 1000.0;
    if (n > 0 && need_tets && voxel_cm3 > 0) {
      // An organ thinner than the sizes comes out as a few tetrahedra of the wrong volume.
      const double error = volume[organ.id] / 1000.0 / voxel_cm3 - 1;
      PROSTASIM_CHECK(std::abs(error) <= 0.5, pipeline::InputError,
                      fmt::format("{}: organ '{}' (id {}, about {:.1f} mm thick) is too small or "
                                  "thin for facet_size_mm {:.2f} / facet_distance_mm {:.2f}: its "
                                  "{} tetrahedra hold {:.2f} cm^3 against {:.2f} cm^3 of voxels; "
                                  "set smaller {} and {}, or clean the label map",
                                  source, organ.name, organ.id, thickness(organ.id), c.facet_size_mm,
                                  c.facet_distance_mm, n, volume[organ.id] / 1000.0, voxel_cm3,
                                  setting_name("facet_size_mm"), setting_name("facet_distance_mm")));
    }
    if (n > 0) continue;
    throw pipeline::InputError(fmt::format(
        "{}: organ '{}' (id {}, {:.2f} cm^3 of voxels, about {:.1f} mm thick) got no {}: too "
        "small or thin for facet_size_mm {:.2f} / facet_distance_mm {:.2f}; set smaller {} and "
        "{}, or clean the label map",
        source, organ.name, organ.id, voxel_cm3, thickness(organ.id),
        need_tets ? "tetrahedra" : "surface triangles", c.facet_size_mm, c.facet_distance_mm,
        setting_name("facet_size_mm"), setting_name("facet_distance_mm")));
  }
}

// The stage option and pipeline.toml key of a criterion, for messages.
std::string setting_name(const std::string& field) {
  // The stage spells the count option --target-tets (pipeline.toml key target_tets).
  const std::string key = field == "target_tet_count" ? "target_tets" : field;
  std::string option = key;
  std::replace(option.begin(), option.end(), '_', '-');
  return fmt::format("--{} (pipeline.toml [stages.mesh.parameters] {})", option, key);
}

struct InputAnalysis {
  std::array<double, 3> spacing_mm{};
  double smallest_spacing_mm = 0, largest_spacing_mm = 0;
  DomainExtent extent;
  std::map<int, double> volume_to_area;  // organ id -> volume / voxel-face area (mm)
  double boundary_area_mm2 = 0;          // every voxel face between two labels, once
  int thinnest_organ = 0;
  std::string thinnest_name;
  double thinnest_mm = 0;  // 2 x volume / area: the thickness of a slab of that organ
};

InputAnalysis analyse_input(const segmentation::LabelImage& labels, const segmentation::OrganTable& organs) {
  InputAnalysis a;
  a.spacing_mm = column_norms(labels.geometry);
  a.smallest_spacing_mm = *std::min_element(a.spacing_mm.begin(), a.spacing_mm.end());
  a.largest_spacing_mm = *std::max_element(a.spacing_mm.begin(), a.spacing_mm.end());
  a.extent = labelled_extent(labels);
  a.volume_to_area = organ_volume_to_area_mm(labels);
  a.boundary_area_mm2 = boundary_area_mm2(labels);
  a.thinnest_mm = std::numeric_limits<double>::max();
  for (const auto& [id, ratio] : a.volume_to_area)
    if (2 * ratio < a.thinnest_mm) {
      a.thinnest_mm = 2 * ratio;
      a.thinnest_organ = id;
      const segmentation::Organ* organ = organs.find_by_id(id);
      a.thinnest_name = organ ? organ->name : std::to_string(id);
    }
  return a;
}

// Why half the largest spacing: a labelled image's boundary is a staircase of voxel steps; a facet
// distance below about half a step makes the surface follow every step (on 3 mm voxels a 1 mm
// distance gave ~3x the tetrahedra of 2 mm).
constexpr double kStudyFacetSizeMm = 4.5;
// Coarsening is always allowed up to 3x; beyond, only while the thinnest organ stays resolved.
constexpr double kMinFacetCoarsening = 3.0;
// Why 0.75 of the thickness: the thin-organ rule gives the thinnest organ half the global facet
// distance, and a chord that far inside a sheet of that thickness still leaves it most of its
// volume (the Slicer thorax's spine, 8.3 mm thick, lost 3.8% at 5 mm); beyond, its two faces
// merge and it collapses (docs/meshing.md, "The 3D Slicer thorax maps").
constexpr double kThinnestDistanceOverThickness = 0.75;
constexpr double kMaxFacetCoarsening = 10.0;

MeshCriteria coarsened(const MeshCriteria& given, const InputAnalysis& input, double factor) {
  MeshCriteria c = given;
  if (given.facet_size_mm <= 0) c.facet_size_mm = kStudyFacetSizeMm * factor;
  if (given.facet_distance_mm <= 0)
    c.facet_distance_mm = std::max(1.0, 0.5 * input.largest_spacing_mm) * factor;
  return c;
}

// The coarsest facets allowed for this input: 3x the defaults, further (up to 10x) while the
// thinnest organ's own facet distance (half the global one) stays within 0.75 of its thickness
// and the facet size within half the labelled domain's smallest side. Why further at all: a
// whole thorax (22 L, 1.2 m^2 of voxel faces on organ boundaries) needs about 6.4x for 35,000
// tetrahedra.
double max_facet_coarsening(const InputAnalysis& input) {
  const double base_distance = std::max(1.0, 0.5 * input.largest_spacing_mm);
  const double resolvable = std::min(2 * kThinnestDistanceOverThickness * input.thinnest_mm / base_distance,
                                     0.5 * input.extent.smallest_side_mm / kStudyFacetSizeMm);
  return std::clamp(resolvable, kMinFacetCoarsening, kMaxFacetCoarsening);
}

MeshCriteria with_input_defaults(const MeshCriteria& given, const InputAnalysis& input) {
  return coarsened(given, input, 1.0);
}

std::string too_many_for_facets(const MeshCriteria& given, const MeshCriteria& c,
                                const InputAnalysis& input, double fewest,
                                const std::string& source) {
  const bool auto_facets = given.facet_size_mm <= 0 || given.facet_distance_mm <= 0;
  return fmt::format(
      "{}: target_tet_count {} cannot be reached: the facet criteria alone (facet_size_mm {:.2f}, "
      "facet_distance_mm {:.2f}) give {:.0f} tetrahedra{}. The input: voxels {:.2f} x {:.2f} x "
      "{:.2f} mm, thinnest organ '{}' about {:.1f} mm thick. Raise {}, or set larger {} and {} "
      "(organs thinner than about twice the facet distance lose volume)",
      source, given.target_tet_count, c.facet_size_mm, c.facet_distance_mm, fewest,
      auto_facets ? fmt::format(" (the input's defaults coarsened {:.1f}x, the most allowed: "
                                "beyond, the thinnest organ's facet distance would exceed {:.0f}% "
                                "of its thickness)",
                                max_facet_coarsening(input), 100 * kThinnestDistanceOverThickness)
                  : "",
      input.spacing_mm[0], input.spacing_mm[1], input.spacing_mm[2], input.thinnest_name,
      input.thinnest_mm, setting_name("target_tet_count"), setting_name("facet_size_mm"),
      setting_name("facet_distance_mm"));
}

// Tetrahedra below the documented minimum dihedral angle: organ, place, angle (worst first).
std::vector<SliverReport> slivers_below(const VolumeMeshResult& result, const segmentation::OrganTable& organs,
                                        double bound_deg) {
  std::vector<SliverReport> out;
  const auto& m = result.mesh;
  for (std::size_t t = 0; t < m.tets.size(); ++t) {
    const auto& tet = m.tets[t];
    const auto angles = dihedral_angles_deg(m.nodes[tet[0]], m.nodes[tet[1]], m.nodes[tet[2]],
                                            m.nodes[tet[3]]);
    const double lowest = *std::min_element(angles.begin(), angles.end());
    if (lowest >= bound_deg) continue;
    SliverReport s;
    s.tet = static_cast<long long>(t);
    s.organ_id = m.tet_organ[t];
    const segmentation::Organ* organ = organs.find_by_id(s.organ_id);
    s.organ = organ ? organ->name : std::to_string(s.organ_id);
    s.min_dihedral_deg = lowest;
    s.centroid_mm = (m.nodes[tet[0]] + m.nodes[tet[1]] + m.nodes[tet[2]] + m.nodes[tet[3]]) / 4.0;
    out.push_back(s);
  }
  std::sort(out.begin(), out.end(), [](const SliverReport& a, const SliverReport& b) {
    return a.min_dihedral_deg != b.min_dihedral_deg ? a.min_dihedral_deg < b.min_dihedral_deg
                                                    : a.tet < b.tet;
  });
  // The worst 100 are enough to say where; mesh_quality counts them all.
  if (out.size() > 100) out.resize(100);
  detail::describe_sliver_places(out, result);
  return out;
}

}  // namespace

nlohmann::json to_json(const std::vector<OptimisationRoundReport>& rounds) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& r : rounds)
    out.push_back({{"perturb_bound_reached_deg", r.perturb_bound_reached_deg},
                   {"perturb_attempts", r.perturb_attempts},
                   {"min_dihedral_deg", r.min_dihedral_deg},
                   {"perturb_seconds", r.perturb_seconds},
                   {"exude_seconds", r.exude_seconds},
                   {"final_pass", r.final_pass},
                   {"refined_slivers", r.refined_slivers},
                   {"refined_points", r.refined_points}});
  return out;
}

nlohmann::json to_json(const std::vector<SliverReport>& slivers) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& s : slivers)
    out.push_back({{"tet", s.tet},
                   {"organ", s.organ},
                   {"organ_id", s.organ_id},
                   {"min_dihedral_deg", s.min_dihedral_deg},
                   {"centroid_mm", {s.centroid_mm.x(), s.centroid_mm.y(), s.centroid_mm.z()}},
                   {"boundary_faces", s.boundary_faces},
                   {"boundary_vertices", s.boundary_vertices},
                   {"materials_at_vertices", s.materials_at_vertices},
                   {"on_image_box", s.on_image_box},
                   {"place", s.place}});
  return out;
}

void check_label_image_for_meshing(const segmentation::LabelImage& labels, const segmentation::OrganTable& organs,
                                   const MeshCriteria& c, const std::string& source) {
  const auto& g = labels.geometry;
  PROSTASIM_CHECK(g.dims[0] >= 2 && g.dims[1] >= 2 && g.dims[2] >= 2, pipeline::InputError,
                  fmt::format("{}: the label map is {}x{}x{} voxels; meshing needs at least 2 "
                              "voxels along every axis", source, g.dims[0], g.dims[1], g.dims[2]));
  PROSTASIM_CHECK(static_cast<std::int64_t>(labels.voxels.size()) == g.voxel_count(), pipeline::InputError,
                  fmt::format("{}: voxel array size does not match the dimensions", source));
  PROSTASIM_CHECK(std::abs(g.voxel_to_world.topLeftCorner<3, 3>().determinant()) > 1e-12,
                  pipeline::InputError, fmt::format("{}: the voxel-to-world affine is singular", source));
  const auto volumes = organ_voxel_volumes(labels);
  PROSTASIM_CHECK(!volumes.empty(), pipeline::InputError,
                  fmt::format("{}: the label map is empty (every voxel is 0)", source));
  for (const auto& [id, volume] : volumes) {
    PROSTASIM_CHECK(id > 0 && id <= 255, pipeline::InputError,
                    fmt::format("{}: label {} is outside 1..255 (expected canonical organ ids)",
                                source, id));
    PROSTASIM_CHECK(organs.find_by_id(id) != nullptr, pipeline::InputError,
                    fmt::format("{}: label {} ({:.2f} cm^3) is not an organ of the organ table",
                                source, id, volume / 1000.0));
  }
  for (const auto& organ : organs.organs())
    PROSTASIM_CHECK(volumes.count(organ.id) > 0, pipeline::InputError,
                    fmt::format("{}: organ '{}' (id {}) of the organ table has no voxels (empty "
                                "label)", source, organ.name, organ.id));
  const DomainExtent extent = labelled_extent(labels);
  PROSTASIM_CHECK(c.facet_size_mm < extent.smallest_side_mm, pipeline::UsageError,
                  fmt::format("{}: facet_size_mm {:.2f} is not smaller than the labelled domain "
                              "(its smallest side is {:.1f} mm); set a smaller {}", source,
                              c.facet_size_mm, extent.smallest_side_mm,
                              setting_name("facet_size_mm")));
  PROSTASIM_CHECK(c.facet_distance_mm < extent.smallest_side_mm / 2, pipeline::UsageError,
                  fmt::format("{}: facet_distance_mm {:.2f} is too large for the labelled domain "
                              "(its smallest side is {:.1f} mm); set a smaller {}", source,
                              c.facet_distance_mm, extent.smallest_side_mm,
                              setting_name("facet_distance_mm")));
  PROSTASIM_CHECK(c.cell_size_mm < extent.smallest_side_mm, pipeline::UsageError,
                  fmt::format("{}: cell_size_mm {:.2f} is not smaller than the labelled domain "
                              "(its smallest side is {:.1f} mm); set a smaller {}", source,
                              c.cell_size_mm, extent.smallest_side_mm,
                              setting_name("cell_size_mm")));
}

namespace {

// Before each CGAL refinement (a whole thorax's first one runs for tens of seconds): what, with
// which criteria, and how many tetrahedra to expect. `expected_tets` 0: no earlier mesh to go by,
// so a rough figure: the facet criteria alone gave 0.95-1.56 x boundary area / (facet size x
// facet distance) tetrahedra on the phantom, the MSD mask, the TotalSegmentator map and the
// Slicer thorax at the input's defaults; a cell size adds about V / (0.234 h^3).
std::string meshing_announcement(const MeshCriteria& c, double cell_size_mm, double expected_tets,
                                 const InputAnalysis& input) {
  const bool rough = expected_tets <= 0;
  if (rough) {
    expected_tets = 1.3 * input.boundary_area_mm2 / (c.facet_size_mm * c.facet_distance_mm);
    if (cell_size_mm > 0) expected_tets += input.extent.volume_mm3 / (0.234 * std::pow(cell_size_mm, 3));
  }
  return fmt::format("  meshing: facet_size_mm {:.2f}, facet_distance_mm {:.2f}, {}: expect about "
                     "{:.0f} tetrahedra{}", c.facet_size_mm, c.facet_distance_mm,
                     cell_size_mm > 0 ? fmt::format("cell_size_mm {:.2f}", cell_size_mm)
                                      : std::string("the facet criteria alone (no cell size)"),
                     expected_tets,
                     rough ? fmt::format(" (rough, from {:.0f} cm^2 of organ boundary)",
                                         input.boundary_area_mm2 / 100)
                           : std::string(" (from the previous mesh)"));
}

VolumeMeshResult mesh_label_image_once(const segmentation::LabelImage& labels, const segmentation::OrganTable& organs,
                                       const MeshSettings& settings, const std::string& source,
                                       bool optimise, double first_expected_tets = 0) {
  validate(settings);
  const MeshCriteria& given = settings.criteria;
  const InputAnalysis input = analyse_input(labels, organs);
  MeshCriteria c = with_input_defaults(given, input);
  check_label_image_for_meshing(labels, organs, c, source);
  const detail::LabelledVoxels voxels = to_cgal_voxels(labels);

  const bool by_count = given.cell_size_mm <= 0;
  const bool adapt_facets = by_count && (given.facet_size_mm <= 0 || given.facet_distance_mm <= 0);
  const double target = double(given.target_tet_count);
  const double tolerance = given.target_tolerance;
  // Why 1.02: exudation removes a few percent of the refined cells (2-4% measured).
  const double aim = 1.02 * target;
  auto off = [&](double n) { return n / aim - 1; };

  std::vector<SizeTrial> trials;
  double trial_seconds = 0;
  double restart_cell_size = given.cell_size_mm > 0 ? given.cell_size_mm : 0.0;
  double facet_factor = 1.0, previous_fewest = 0, fewest_here = 0;
  double expected_tets = first_expected_tets;  // the next mesh's count as predicted (0: none yet)
  std::vector<std::pair<double, double>> cell_points;  // (cell size, count), these facet criteria
  std::vector<std::pair<double, double>> fewest_at;  // (facet coarsening factor, facet-only count)
  for (int attempt = 0;; ++attempt) {
    PROSTASIM_CHECK(attempt < settings.max_size_trials, pipeline::UsageError,
                    fmt::format("{}: target_tet_count {} was not reached within {:.0f}% in {} "
                                "meshes; set {} instead", source, given.target_tet_count,
                                tolerance * 100, attempt, setting_name("cell_size_mm")));
    // Each refinement's count decides the next: coarser facets (start again), a smaller cell
    // size (refine the same triangulation further), or done.
    enum class Next { optimise, coarser_facets, restart } decision = Next::optimise;
    double h = restart_cell_size;
    // First guess: the cells a cell size adds to the facet-only count, about V / (0.234 h^3)
    // (measured on the phantom). Then log(count) against log(cell size) through the two
    // refinements that bracket the wanted count (interpolation), or the last two (secant).
    auto cell_size_for = [&](double count) {
      if (cell_points.size() < 2)
        return std::cbrt(input.extent.volume_mm3 /
                         (0.234 * std::max(count - fewest_here, 0.1 * count)));
      std::pair<double, double> a = cell_points[cell_points.size() - 2], b = cell_points.back();
      for (const auto& lo : cell_points)
        for (const auto& hi : cell_points)
          if (lo.second < count && hi.second > count &&
              (a.second >= count || b.second <= count || hi.second - lo.second < b.second - a.second))
            a = lo, b = hi;
      double slope = -3.0;
      if (std::abs(std::log(a.first / b.first)) > 1e-6)
        slope = std::clamp(std::log(a.second / b.second) / std::log(a.first / b.first), -4.0, -0.3);
      return b.first * std::exp(std::log(count / b.second) / slope);
    };
    auto announce_refinement = [&] {
      if (settings.progress)
        settings.progress(fmt::format("  refining further: cell_size_mm {:.2f}, aiming at {:.0f} tetrahedra", h, aim));
    };
    auto next_cell_size = [&](long long cells) -> double {
      const double n = double(cells);
      trials.push_back({h, cells, 0.0});
      if (settings.progress)
        settings.progress(fmt::format("  refined: facet_size_mm {:.2f}, facet_distance_mm {:.2f}, "
                                      "cell_size_mm {:.2f} (0 = none): {} tetrahedra",
                                      c.facet_size_mm, c.facet_distance_mm, h, cells));
      if (!by_count) return 0.0;
      if (h <= 0) {
        // The facet criteria alone: the fewest tetrahedra any cell size can give.
        if (off(n) > 0.8 * tolerance) {
          if (adapt_facets) {
            decision = Next::coarser_facets;
            previous_fewest = n;
            return -1.0;
          }
          // The user's own facet criteria: a setting to change (usage).
          throw pipeline::UsageError(too_many_for_facets(given, c, input, n, source));
        }
        if (off(n) >= -tolerance / 3) return 0.0;
        fewest_here = n;
        cell_points.clear();
        h = std::min(cell_size_for(aim), 0.9 * input.extent.smallest_side_mm);
        announce_refinement();
        return h;
      }
      // Refinement only adds points: a count above the window's lower edge is final (or, past
      // the upper edge, a reason to mesh again from the interpolated cell size).
      cell_points.emplace_back(h, n);
      if (off(n) > 0.8 * tolerance) {
        restart_cell_size = cell_size_for(aim);
        expected_tets = aim;
        decision = Next::restart;
        return -1.0;
      }
      if (off(n) >= -tolerance / 3) return 0.0;
      const double next = std::clamp(cell_size_for(aim), h / 2, 0.995 * h);
      PROSTASIM_CHECK(next >= 0.5 * input.smallest_spacing_mm, pipeline::UsageError,
                      fmt::format("{}: target_tet_count {} cannot be reached: it needs a cell "
                                  "size below half a voxel ({:.2f} mm); lower {}", source,
                                  given.target_tet_count, next, setting_name("target_tet_count")));
      h = next;
      announce_refinement();
      return h;
    };
    auto p = run_parameters(c, restart_cell_size, input.volume_to_area);
    p.optimise = optimise;
    p.optimisation = settings.optimisation;
    p.seed = settings.seed;
    p.progress = settings.progress;
    if (settings.progress) settings.progress(meshing_announcement(c, restart_cell_size, expected_tets, input));
    pipeline::Stopwatch watch;
    detail::RawComplex raw = detail::mesh_labelled_voxels(voxels, p, next_cell_size);
    for (std::size_t i = 0; i < raw.refine_steps.size() && i < trials.size(); ++i)
      trials[trials.size() - raw.refine_steps.size() + i].seconds = raw.refine_steps[i].seconds;
    if (raw.stopped_before_optimisation) {
      trial_seconds += watch.seconds();
      if (decision == Next::coarser_facets) {
        fewest_at.emplace_back(facet_factor, previous_fewest);
        // Surface-bound counts fall about as factor^-1.5 here; a secant corrects it per input.
        double slope = -1.5;
        if (fewest_at.size() >= 2) {
          const auto [f0, n0] = fewest_at[fewest_at.size() - 2];
          const auto [f1, n1] = fewest_at.back();
          slope = std::clamp(std::log(n1 / n0) / std::log(f1 / f0), -3.0, -0.5);
        }
        // Even the coarsest facets allowed give too many: the input's fault (organs too thin or
        // too detailed for that count), exit 3.
        PROSTASIM_CHECK(facet_factor < max_facet_coarsening(input), pipeline::InputError,
                        too_many_for_facets(given, c, input, previous_fewest, source));
        const double previous_factor = facet_factor;
        facet_factor = std::min(
            max_facet_coarsening(input),
            facet_factor *
                std::clamp(std::exp(std::log(0.95 * aim / previous_fewest) / slope), 1.05, 2.5));
        expected_tets = previous_fewest * std::pow(facet_factor / previous_factor, slope);
        c = coarsened(given, input, facet_factor);
        check_label_image_for_meshing(labels, organs, c, source);
      }
      continue;
    }
    VolumeMeshResult result = to_world(raw, labels, organs);
    result.cell_size_mm = raw.refine_steps.empty() ? 0.0 : raw.refine_steps.back().cell_size_mm;
    result.facet_size_mm_used = c.facet_size_mm;
    result.facet_distance_mm_used = c.facet_distance_mm;
    result.trials = std::move(trials);
    result.trial_seconds = trial_seconds;
    for (const auto& r : raw.rounds)
      result.optimisation_rounds.push_back({r.perturb_bound_reached_deg, r.perturb_attempts,
                                            r.min_dihedral_deg, r.perturb_seconds, r.exude_seconds,
                                            r.final_pass, r.refined_slivers, r.refined_points});
    require_every_organ_meshed(result, organs, c, input.volume_to_area, source, true);
    if (by_count) {
      const double miss = double(result.mesh.tet_count()) / target - 1;
      PROSTASIM_CHECK(std::abs(miss) <= tolerance, pipeline::UsageError,
                      fmt::format("{}: target_tet_count {} missed: the optimised mesh has {} "
                                  "tetrahedra ({:+.1f}%, allowed {:.0f}%); set {} instead",
                                  source, given.target_tet_count, result.mesh.tet_count(),
                                  miss * 100, tolerance * 100, setting_name("cell_size_mm")));
    }
    if (optimise) result.slivers = slivers_below(result, organs, settings.optimisation.min_dihedral_deg);
    return result;
  }
}

VolumeMeshResult mesh_label_image_with_fallback(const segmentation::LabelImage& labels,
                                                const segmentation::OrganTable& organs,
                                                const MeshSettings& settings, const std::string& source,
                                                bool optimise) {
  const MeshOptimisation& o = settings.optimisation;
  const double fallback_bound = o.min_dihedral_deg + 1.0;
  const bool may_fall_back = optimise && o.perturb && o.sliver_bound_deg < fallback_bound;
  // Why no local refinement around the slivers in a run the fallback below may follow: it is
  // the last resort (it adds points), and the fallback alone meets the minimum on the
  // TotalSegmentator map (same mesh as before it existed).
  MeshSettings first = settings;
  if (may_fall_back) first.optimisation.sliver_refinements = 0;
  VolumeMeshResult result = mesh_label_image_once(labels, organs, first, source, optimise);
  if (!may_fall_back || result.optimisation_rounds.empty() ||
      result.optimisation_rounds.back().min_dihedral_deg >= o.min_dihedral_deg)
    return result;
  // Why once more at 1 degree above the minimum: a bound at the minimum itself is a third faster
  // (the perturber's last 1-degree step costs the most) and meets it on the phantom and the MSD
  // mask, but on the TotalSegmentator map it left two tetrahedra at 10.46 deg that no final pass
  // freed, where the 13 deg rounds and final passes reached 12.00. The same seed, so the same
  // mesh as a 13 deg run from the start; its time is added to the first run's.
  if (settings.progress)
    settings.progress(fmt::format("  minimum dihedral {:.2f} deg below {:.1f} deg with sliver bound "
                                  "{:.1f} deg: meshing again with sliver bound {:.1f} deg",
                                  result.optimisation_rounds.back().min_dihedral_deg,
                                  o.min_dihedral_deg, o.sliver_bound_deg, fallback_bound));
  MeshSettings again = settings;
  again.optimisation.sliver_bound_deg = fallback_bound;
  // The facet criteria the first run settled on: the search for them (a whole thorax tries 1x to
  // 6.4x, most of its meshing time) would end at the same ones, since refinement does not depend
  // on the sliver bound; from them the cell-size trials repeat as before (same mesh).
  again.criteria.facet_size_mm = result.facet_size_mm_used;
  again.criteria.facet_distance_mm = result.facet_distance_mm_used;
  // Its first refinement repeats the first run's last one with the facet criteria alone.
  double facet_only_tets = 0;
  for (const SizeTrial& t : result.trials)
    if (t.cell_size_mm <= 0) facet_only_tets = double(t.tets);
  VolumeMeshResult second = mesh_label_image_once(labels, organs, again, source, optimise, facet_only_tets);
  second.trial_seconds += result.trial_seconds + result.refine_seconds + result.lloyd_seconds +
                          result.odt_seconds + result.perturb_seconds + result.exude_seconds;
  return second;
}

}  // namespace

VolumeMeshResult mesh_label_image(const segmentation::LabelImage& labels, const segmentation::OrganTable& organs,
                                  const MeshSettings& settings, const std::string& source,
                                  bool optimise) {
  VolumeMeshResult result = mesh_label_image_with_fallback(labels, organs, settings, source, optimise);
  // Refused here, before anything is written: a mesh in several pieces cannot be simulated.
  require_one_piece(result.mesh, source);
  return result;
}

VolumeMeshResult mesh_label_surfaces(const segmentation::LabelImage& labels, const segmentation::OrganTable& organs,
                                     const MeshCriteria& criteria, unsigned seed,
                                     const std::string& source,
                                     const std::map<int, double>& organ_facet_size_mm,
                                     const std::map<int, double>& organ_facet_distance_mm) {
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
  for (const auto& [organ, size] : organ_facet_size_mm) {
    PROSTASIM_CHECK(organ > 0 && organ < 256 && size > 0, pipeline::InternalError,
                    fmt::format("organ facet size {} for label {} out of range", size, organ));
    p.organ_facet_size_mm[organ] = size;
  }
  for (const auto& [organ, distance] : organ_facet_distance_mm) {
    PROSTASIM_CHECK(organ > 0 && organ < 256 && distance > 0, pipeline::InternalError,
                    fmt::format("organ facet distance {} for label {} out of range", distance, organ));
    p.organ_facet_distance_mm[organ] = distance;
  }
  // Why protect the junction curves here: unprotected, CGAL put the vertices where three
  // materials meet on one of the patches and the third organ's facets reached over to them, up to
  // 3 voxels from that organ (2-3% of the prostate's and bladder's vertices on the phantom).
  // Without optimisation their frozen vertices cost nothing (see mesh_label_image for why the
  // volume mesh does not protect them).
  p.protect_junctions = true;
  p.optimise = false;
  p.seed = seed;
  const detail::RawComplex raw = detail::mesh_labelled_voxels(to_cgal_voxels(labels), p);
  VolumeMeshResult result = to_world(raw, labels, organs);
  result.refine_seconds = raw.refine_seconds;
  require_every_organ_meshed(result, organs, criteria, organ_volume_to_area_mm(labels), source, false);
  return result;
}

}  // namespace prostasim::meshing
