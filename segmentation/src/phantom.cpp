#include "prostasim/segmentation/phantom.hpp"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/label_ops.hpp"

namespace prostasim::segmentation {
namespace {

constexpr double pi = 3.14159265358979323846;

// A smooth random perturbation of the unit sphere: sum of a few plane waves in the direction.
struct SphereRipple {
  std::vector<Eigen::Vector3d> directions;
  std::vector<double> frequencies, phases, amplitudes;

  SphereRipple(std::mt19937_64& rng, double amplitude) {
    std::normal_distribution<double> normal(0.0, 1.0);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    constexpr int terms = 6;
    for (int t = 0; t < terms; ++t) {
      Eigen::Vector3d d(normal(rng), normal(rng), normal(rng));
      directions.push_back(d.normalized());
      frequencies.push_back(1.0 + std::floor(2.0 * uniform(rng)));  // 1 or 2 lobes
      phases.push_back(2 * pi * uniform(rng));
      amplitudes.push_back(amplitude * (2.0 * uniform(rng) - 1.0) / std::sqrt(terms / 2.0));
    }
  }
  double operator()(const Eigen::Vector3d& unit) const {
    double value = 0;
    for (std::size_t t = 0; t < directions.size(); ++t)
      value += amplitudes[t] * std::cos(pi * frequencies[t] * directions[t].dot(unit) + phases[t]);
    return value;
  }
};

// The anatomy in its own frame (before the pelvic tilt). Each `in_*` takes anatomical-frame mm.
class Anatomy {
 public:
  Anatomy(const PhantomParameters& p, std::mt19937_64& rng)
      : prostate_ripple_(rng, p.shape_irregularity), bladder_ripple_(rng, p.shape_irregularity) {
    const double s = p.scale;
    prostate_centre = Eigen::Vector3d(0.0, 5.0, -12.0);
    prostate_semi = Eigen::Vector3d(p.prostate_size_mm[0], p.prostate_size_mm[1],
                                    p.prostate_size_mm[2]) * (0.5 * s);
    apex_taper = p.prostate_apex_taper;
    bladder_semi =
        Eigen::Vector3d(p.bladder_size_mm[0], p.bladder_size_mm[1], p.bladder_size_mm[2]) *
        (0.5 * s);
    // The bladder rests on the prostate base (5 mm of overlap: the prostate is painted over it).
    bladder_centre = prostate_centre +
                     Eigen::Vector3d(0.0, 7.0 * s, prostate_semi.z() + bladder_semi.z() - 5.0 * s);
    lumen_radius = 0.5 * p.rectal_lumen_diameter_mm * s;
    wall_thickness = p.rectal_wall_thickness_mm * s;
    const double outer = lumen_radius + wall_thickness;
    // The rectal wall presses into the prostate's posterior face: a prostate-rectum interface.
    rectal_axis_y = prostate_centre.y() - prostate_semi.y() - outer + p.prostate_rectum_overlap_mm * s;
    rectal_top_z = prostate_centre.z() + 35.0 * s;  // dome ~10 mm below the box top
    pubic_centre = prostate_centre + Eigen::Vector3d(0.0, 0.0, 4.0 * s);
    pubic_radius = 33.0 * s;
    pubic_half_thickness = 4.5 * s;
    pubic_half_height = 10.0 * s;
    pubic_half_angle = 65.0 * pi / 180.0;
    spine_zc = prostate_centre.z() + 17.0 * s;
    spine_front_y = rectal_axis_y - outer - 6.5 * s;
    spine_curvature = 0.002 / s;
    spine_thickness = 9.0 * s;
    spine_z_min = spine_zc - 35.0 * s;
    spine_z_max = spine_zc + 40.0 * s;
    spine_half_width_bottom = 20.0 * s;
    spine_half_width_top = 35.0 * s;
  }

  // Normalised radius of the prostate (< 1 inside), before the rectal cut.
  bool in_prostate_shape(const Eigen::Vector3d& q) const {
    const Eigen::Vector3d d = q - prostate_centre;
    const double uz = d.z() / prostate_semi.z();
    const double width = std::max(0.3, 1.0 + apex_taper * uz);  // wider at the base (superior)
    const Eigen::Vector3d u(d.x() / (prostate_semi.x() * width),
                            d.y() / (prostate_semi.y() * width), uz);
    const double r = u.norm();
    if (r > 1.5) return false;
    return r < 1.0 + (r > 1e-9 ? prostate_ripple_(u / r) : 0.0);
  }
  bool in_bladder(const Eigen::Vector3d& q) const {
    const Eigen::Vector3d u = (q - bladder_centre).cwiseQuotient(bladder_semi);
    const double r = u.norm();
    if (r > 1.5) return false;
    return r < 1.0 + (r > 1e-9 ? bladder_ripple_(u / r) : 0.0);
  }
  // Distance from the rectal axis (a straight tube up to rectal_top_z, closed by a half sphere).
  double rectal_radius_of(const Eigen::Vector3d& q) const {
    const double dz = std::max(0.0, q.z() - rectal_top_z);
    return std::sqrt(q.x() * q.x() + (q.y() - rectal_axis_y) * (q.y() - rectal_axis_y) + dz * dz);
  }
  bool in_rectal_lumen(const Eigen::Vector3d& q) const { return rectal_radius_of(q) < lumen_radius; }
  bool in_rectum_outer(const Eigen::Vector3d& q) const {
    return rectal_radius_of(q) < lumen_radius + wall_thickness;
  }
  bool in_prostate(const Eigen::Vector3d& q) const {
    return in_prostate_shape(q) && !in_rectum_outer(q);
  }
  bool in_pubic_bone(const Eigen::Vector3d& q) const {
    const Eigen::Vector3d d = q - pubic_centre;
    if (std::abs(d.z()) > pubic_half_height) return false;
    const double radius = std::hypot(d.x(), d.y());
    if (std::abs(radius - pubic_radius) > pubic_half_thickness) return false;
    return std::atan2(std::abs(d.x()), d.y()) < pubic_half_angle;  // anterior arch, open behind
  }
  bool in_spine(const Eigen::Vector3d& q) const {
    if (q.z() < spine_z_min || q.z() > spine_z_max) return false;
    const double t = (q.z() - spine_z_min) / (spine_z_max - spine_z_min);
    const double half_width = spine_half_width_bottom + t * (spine_half_width_top - spine_half_width_bottom);
    if (std::abs(q.x()) > half_width) return false;
    // Concave anteriorly (the sacral hollow): the front bends forward away from spine_zc.
    const double front = spine_front_y + spine_curvature * (q.z() - spine_zc) * (q.z() - spine_zc);
    return q.y() <= front && q.y() > front - spine_thickness;
  }

  Eigen::Vector3d prostate_centre, prostate_semi, bladder_centre, bladder_semi, pubic_centre;
  double apex_taper, lumen_radius, wall_thickness, rectal_axis_y, rectal_top_z;
  double pubic_radius, pubic_half_thickness, pubic_half_height, pubic_half_angle;
  double spine_zc, spine_front_y, spine_curvature, spine_thickness, spine_z_min, spine_z_max;
  double spine_half_width_bottom, spine_half_width_top;

 private:
  SphereRipple prostate_ripple_, bladder_ripple_;
};

void check_range(double value, double low, double high, const std::string& name) {
  PROSTASIM_CHECK(std::isfinite(value) && value >= low && value <= high, pipeline::UsageError,
                  fmt::format("phantom parameter {} = {} is outside [{}, {}]", name, value, low,
                              high));
}

void validate(const PhantomParameters& p) {
  for (int a = 0; a < 3; ++a) {
    check_range(p.box_size_mm[a], 60.0, 400.0, "box_size_mm");
    check_range(p.prostate_size_mm[a], 15.0, 80.0, "prostate_size_mm");
    check_range(p.bladder_size_mm[a], 15.0, 120.0, "bladder_size_mm");
  }
  check_range(p.spacing_mm, 0.25, 4.0, "spacing_mm");
  check_range(p.scale, 0.7, 1.3, "scale");
  check_range(p.pelvic_tilt_deg, -25.0, 25.0, "pelvic_tilt_deg");
  check_range(p.prostate_apex_taper, 0.0, 0.5, "prostate_apex_taper");
  check_range(p.shape_irregularity, 0.0, 0.2, "shape_irregularity");
  check_range(p.rectal_lumen_diameter_mm, 8.0, 40.0, "rectal_lumen_diameter_mm");
  check_range(p.rectal_wall_thickness_mm, 3.0, 10.0, "rectal_wall_thickness_mm");
  check_range(p.prostate_rectum_overlap_mm, 0.0, 8.0, "prostate_rectum_overlap_mm");
  check_range(p.noise_sigma, 0.0, 500.0, "noise_sigma");
  check_range(p.bias_field_amplitude, 0.0, 0.5, "bias_field_amplitude");
  check_range(p.psf_sigma_mm, 0.0, 3.0, "psf_sigma_mm");
}

void gaussian_blur(IntensityImage& image, double sigma_voxels) {
  if (sigma_voxels <= 0.05) return;
  const int radius = static_cast<int>(std::ceil(3.0 * sigma_voxels));
  std::vector<double> kernel(2 * radius + 1);
  double total = 0;
  for (int t = -radius; t <= radius; ++t)
    total += kernel[t + radius] = std::exp(-0.5 * t * t / (sigma_voxels * sigma_voxels));
  for (double& w : kernel) w /= total;
  const auto& g = image.geometry;
  const std::int64_t strides[3] = {1, g.dims[0], g.dims[0] * g.dims[1]};
  std::vector<float> line;
  for (int axis = 0; axis < 3; ++axis) {
    const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
    const std::int64_t n = g.dims[axis];
    line.resize(static_cast<std::size_t>(n));
    for (std::int64_t u = 0; u < g.dims[a1]; ++u)
      for (std::int64_t w = 0; w < g.dims[a2]; ++w) {
        const std::int64_t base = u * strides[a1] + w * strides[a2];
        for (std::int64_t t = 0; t < n; ++t) line[t] = image.voxels[base + t * strides[axis]];
        for (std::int64_t t = 0; t < n; ++t) {
          double value = 0;
          for (int o = -radius; o <= radius; ++o) {
            const std::int64_t s = std::clamp<std::int64_t>(t + o, 0, n - 1);  // replicate edges
            value += kernel[o + radius] * line[s];
          }
          image.voxels[base + t * strides[axis]] = static_cast<float>(value);
        }
      }
  }
}

int organ_id(const OrganIds& ids, const std::string& name) {
  const auto it = ids.find(name);
  PROSTASIM_CHECK(it != ids.end(), pipeline::InputError,
                  fmt::format("the organ table has no organ named {} (the phantom needs it)", name));
  return it->second;
}

}  // namespace

nlohmann::json to_json(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

Eigen::Vector3d vector3_from_json(const nlohmann::json& j, const std::string& what) {
  PROSTASIM_CHECK(j.is_array() && j.size() == 3, pipeline::InputError,
                  fmt::format("{} must be an array of three numbers", what));
  return Eigen::Vector3d(j[0].get<double>(), j[1].get<double>(), j[2].get<double>());
}

PhantomParameters PhantomParameters::from_json(const nlohmann::json& json, const std::string& source) {
  PhantomParameters p;
  PROSTASIM_CHECK(json.is_object(), pipeline::UsageError, fmt::format("{}: phantom parameters must be a JSON object", source));
  auto array3 = [&](const nlohmann::json& value, const std::string& key) {
    PROSTASIM_CHECK(value.is_array() && value.size() == 3, pipeline::UsageError,
                    fmt::format("{}: {} must be an array of three numbers", source, key));
    return std::array<double, 3>{value[0].get<double>(), value[1].get<double>(), value[2].get<double>()};
  };
  try {
    for (const auto& [key, value] : json.items()) {
      if (key == "seed") p.seed = value.get<std::uint64_t>();
      else if (key == "box_size_mm") p.box_size_mm = array3(value, key);
      else if (key == "spacing_mm") p.spacing_mm = value.get<double>();
      else if (key == "scale") p.scale = value.get<double>();
      else if (key == "pelvic_tilt_deg") p.pelvic_tilt_deg = value.get<double>();
      else if (key == "prostate_size_mm") p.prostate_size_mm = array3(value, key);
      else if (key == "prostate_apex_taper") p.prostate_apex_taper = value.get<double>();
      else if (key == "shape_irregularity") p.shape_irregularity = value.get<double>();
      else if (key == "bladder_size_mm") p.bladder_size_mm = array3(value, key);
      else if (key == "rectal_lumen_diameter_mm") p.rectal_lumen_diameter_mm = value.get<double>();
      else if (key == "rectal_wall_thickness_mm") p.rectal_wall_thickness_mm = value.get<double>();
      else if (key == "prostate_rectum_overlap_mm") p.prostate_rectum_overlap_mm = value.get<double>();
      else if (key == "noise_sigma") p.noise_sigma = value.get<double>();
      else if (key == "bias_field_amplitude") p.bias_field_amplitude = value.get<double>();
      else if (key == "psf_sigma_mm") p.psf_sigma_mm = value.get<double>();
      else if (key == "intensity") {
        for (const auto& [organ, level] : value.items()) p.intensity[organ] = level.get<double>();
      } else if (key.rfind("_", 0) == 0 || key == "comment") {
        continue;  // comments
      } else {
        throw pipeline::UsageError(fmt::format("{}: unknown phantom parameter \"{}\"", source, key));
      }
    }
  } catch (const nlohmann::json::exception& e) {
    throw pipeline::UsageError(fmt::format("{}: bad phantom parameter value ({})", source, e.what()));
  }
  return p;
}

nlohmann::json PhantomParameters::to_json() const {
  return {{"seed", seed},
          {"box_size_mm", box_size_mm},
          {"spacing_mm", spacing_mm},
          {"scale", scale},
          {"pelvic_tilt_deg", pelvic_tilt_deg},
          {"prostate_size_mm", prostate_size_mm},
          {"prostate_apex_taper", prostate_apex_taper},
          {"shape_irregularity", shape_irregularity},
          {"bladder_size_mm", bladder_size_mm},
          {"rectal_lumen_diameter_mm", rectal_lumen_diameter_mm},
          {"rectal_wall_thickness_mm", rectal_wall_thickness_mm},
          {"prostate_rectum_overlap_mm", prostate_rectum_overlap_mm},
          {"noise_sigma", noise_sigma},
          {"bias_field_amplitude", bias_field_amplitude},
          {"psf_sigma_mm", psf_sigma_mm},
          {"intensity", intensity}};
}

nlohmann::json Phantom::description() const {
  nlohmann::json markers_json = nlohmann::json::array();
  for (const auto& m : markers)
    markers_json.push_back({{"marker", m.id}, {"position_mm", to_json(m.position_mm)}, {"where", m.where}});
  nlohmann::json seeds = nlohmann::json::object();
  for (const auto& [organ, point] : geometry.seed_points_mm) seeds[organ] = to_json(point);
  const auto& g = geometry;
  return {{"parameters", parameters.to_json()},
          {"frame", "RAS+ mm (NIfTI): +x patient right, +y anterior, +z superior"},
          {"geometry",
           {{"box_min_mm", g.box_min_mm},
            {"box_max_mm", g.box_max_mm},
            {"dims", labels.geometry.dims},
            {"prostate_centre_mm", to_json(g.prostate_centre_mm)},
            {"prostate_semi_axes_mm", to_json(g.prostate_semi_axes_mm)},
            {"bladder_centre_mm", to_json(g.bladder_centre_mm)},
            {"pubic_bone_centre_mm", to_json(g.pubic_bone_centre_mm)},
            {"spine_centre_mm", to_json(g.spine_centre_mm)},
            {"rectal_axis_point_mm", to_json(g.rectal_axis_point_mm)},
            {"rectal_axis_direction", to_json(g.rectal_axis_direction)},
            {"rectal_lumen_radius_mm", g.rectal_lumen_radius_mm},
            {"rectal_wall_thickness_mm", g.rectal_wall_thickness_mm},
            {"rectal_lumen_opens", "inferior box face (z = box_min_mm[2])"},
            {"seed_points_mm", seeds}}},
          {"markers", markers_json},
          {"thin_gap_voxels_closed", thin_gap_voxels_closed},
          {"spur_voxels_removed", spur_voxels_removed}};
}

namespace {

// World = R (anatomical - pivot) + pivot: the pelvic tilt about x through the prostate centre.
struct PelvicTilt {
  Eigen::Vector3d pivot;
  Eigen::Matrix3d rotation;
  PelvicTilt(const Anatomy& anatomy, double tilt_deg)
      : pivot(anatomy.prostate_centre),
        rotation(Eigen::AngleAxisd(tilt_deg * pi / 180.0, Eigen::Vector3d::UnitX()).toRotationMatrix()) {}
  Eigen::Vector3d to_world(const Eigen::Vector3d& q) const { return rotation * (q - pivot) + pivot; }
  Eigen::Vector3d to_anatomical(const Eigen::Vector3d& p) const { return rotation.transpose() * (p - pivot) + pivot; }
};

// The grid: an axis-aligned box centred on the world origin.
void make_grid(const PhantomParameters& parameters, Phantom& phantom) {
  ImageGeometry& grid = phantom.labels.geometry;
  const double h = parameters.spacing_mm;
  for (int a = 0; a < 3; ++a) {
    grid.dims[a] = std::max<std::int64_t>(8, std::llround(parameters.box_size_mm[a] / h));
    grid.spacing_mm[a] = h;
    const double size = grid.dims[a] * h;
    phantom.geometry.box_min_mm[a] = -0.5 * size;
    phantom.geometry.box_max_mm[a] = 0.5 * size;
    grid.voxel_to_world(a, a) = h;
    grid.voxel_to_world(a, 3) = -0.5 * size + 0.5 * h;
  }
}

// Labels, painted in order: later organs win where shapes overlap (they then abut).
void paint_labels(const Anatomy& anatomy, const PelvicTilt& tilt, const OrganIds& organ_ids, Phantom& phantom) {
  const int adipose = organ_id(organ_ids, "adipose");
  const int prostate = organ_id(organ_ids, "prostate");
  const int bladder = organ_id(organ_ids, "bladder");
  const int rectal_wall = organ_id(organ_ids, "rectal_wall");
  const int pubic_bone = organ_id(organ_ids, "pubic_bone");
  const int spine = organ_id(organ_ids, "spine");
  const ImageGeometry& grid = phantom.labels.geometry;
  phantom.labels.voxels.assign(static_cast<std::size_t>(grid.voxel_count()), adipose);
  for (std::int64_t k = 0; k < grid.dims[2]; ++k)
    for (std::int64_t j = 0; j < grid.dims[1]; ++j)
      for (std::int64_t i = 0; i < grid.dims[0]; ++i) {
        const Eigen::Vector3d q = tilt.to_anatomical(grid.world_point(i, j, k));
        std::int32_t label = adipose;
        if (anatomy.in_bladder(q)) label = bladder;
        if (anatomy.in_prostate_shape(q)) label = prostate;
        if (anatomy.in_spine(q)) label = spine;
        if (anatomy.in_pubic_bone(q)) label = pubic_bone;
        if (anatomy.in_rectum_outer(q)) label = anatomy.in_rectal_lumen(q) ? 0 : rectal_wall;
        phantom.labels.at(i, j, k) = label;
      }
  // Thin layers of adipose between organs (where curved shapes almost touch) would mesh into
  // slivers and voids: close gaps of up to 2 voxels.
  // Slivers of organs one voxel thin go too; each fix can create the other, so alternate.
  for (int round = 0; round < 6; ++round) {
    const std::int64_t gaps = close_thin_gaps(phantom.labels, adipose, 2);
    const std::int64_t spurs = remove_one_voxel_spurs(phantom.labels, adipose);
    phantom.thin_gap_voxels_closed += gaps;
    phantom.spur_voxels_removed += spurs;
    if (gaps == 0 && spurs == 0) break;
  }
}

// Derived geometry, in world coordinates: organ centres, the rectal axis, seed points.
void derive_geometry(const Anatomy& anatomy, const PelvicTilt& tilt, double h, PhantomGeometry& geo) {
  geo.prostate_centre_mm = tilt.to_world(anatomy.prostate_centre);
  geo.prostate_semi_axes_mm = anatomy.prostate_semi;
  geo.bladder_centre_mm = tilt.to_world(anatomy.bladder_centre);
  geo.pubic_bone_centre_mm = tilt.to_world(anatomy.pubic_centre + Eigen::Vector3d(0, anatomy.pubic_radius, 0));
  const Eigen::Vector3d spine_centre(0.0, anatomy.spine_front_y - 0.5 * anatomy.spine_thickness, anatomy.spine_zc);
  geo.spine_centre_mm = tilt.to_world(spine_centre);
  const Eigen::Vector3d axis_point(0.0, anatomy.rectal_axis_y, anatomy.prostate_centre.z());
  geo.rectal_axis_point_mm = tilt.to_world(axis_point);
  geo.rectal_axis_direction = tilt.rotation * Eigen::Vector3d::UnitZ();
  geo.rectal_lumen_radius_mm = anatomy.lumen_radius;
  geo.rectal_wall_thickness_mm = anatomy.wall_thickness;
  geo.rectal_top_z_mm = anatomy.rectal_top_z;
  geo.seed_points_mm["prostate"] =
      tilt.to_world(anatomy.prostate_centre + Eigen::Vector3d(0, 0.2 * anatomy.prostate_semi.y(), 0));
  geo.seed_points_mm["bladder"] = geo.bladder_centre_mm;
  geo.seed_points_mm["rectal_wall"] =
      tilt.to_world(axis_point - Eigen::Vector3d(0, anatomy.lumen_radius + 0.5 * anatomy.wall_thickness, 0));
  geo.seed_points_mm["rectal_lumen"] = geo.rectal_axis_point_mm;
  geo.seed_points_mm["pubic_bone"] = geo.pubic_bone_centre_mm;
  geo.seed_points_mm["spine"] = geo.spine_centre_mm;
  geo.seed_points_mm["adipose"] = Eigen::Vector3d(geo.box_max_mm[0] - 5 * h, geo.box_max_mm[1] - 5 * h,
                                                  geo.box_min_mm[2] + 5 * h);
}

// Eight markers on the prostate surface (ids as in the study; 6 and 8 face the rectal wall).
std::vector<PhantomMarker> place_markers(const Anatomy& anatomy, const PelvicTilt& tilt) {
  struct MarkerDirection {
    int id;
    Eigen::Vector3d direction;
    const char* where;
  };
  const std::vector<MarkerDirection> directions = {
      {1, {0.0, 1.0, 0.3}, "anterior"},
      {2, {1.0, 0.2, 0.0}, "right lateral"},
      {3, {-1.0, 0.2, 0.0}, "left lateral"},
      {4, {0.0, 0.2, 1.0}, "superior (base)"},
      {5, {0.0, 0.0, -1.0}, "inferior (apex)"},
      {6, {0.35, -1.0, 0.15}, "posterior right, on the rectal wall interface"},
      {7, {0.6, 0.6, -0.5}, "right anterior inferior"},
      {8, {-0.35, -1.0, -0.15}, "posterior left, on the rectal wall interface"}};
  std::vector<PhantomMarker> markers;
  for (const auto& d : directions) {
    const Eigen::Vector3d unit = d.direction.normalized();
    // Bisection for the first exit from the prostate along the ray from its centre.
    double inside = 0.0, outside = 2.0 * anatomy.prostate_semi.maxCoeff();
    for (double t = 0.0; t < outside; t += 0.25) {
      if (!anatomy.in_prostate(anatomy.prostate_centre + t * unit)) {
        outside = t;
        break;
      }
      inside = t;
    }
    for (int it = 0; it < 40; ++it) {
      const double mid = 0.5 * (inside + outside);
      (anatomy.in_prostate(anatomy.prostate_centre + mid * unit) ? inside : outside) = mid;
    }
    markers.push_back({d.id, tilt.to_world(anatomy.prostate_centre + inside * unit), d.where});
  }
  return markers;
}

// MR-like image: organ intensities, point spread, smooth bias field, Rician noise.
void synthesize_mr(const PhantomParameters& parameters, const OrganIds& organ_ids, Phantom& phantom) {
  const ImageGeometry& grid = phantom.labels.geometry;
  const PhantomGeometry& geo = phantom.geometry;
  std::map<int, double> level_of_label;
  auto level = [&](const std::string& organ) {
    const auto it = parameters.intensity.find(organ);
    PROSTASIM_CHECK(it != parameters.intensity.end(), pipeline::UsageError,
                    fmt::format("phantom parameter intensity has no value for {}", organ));
    return it->second;
  };
  level_of_label[0] = level("outside");
  for (const auto& [organ, id] : organ_ids) level_of_label[id] = level(organ);
  IntensityImage& mr = phantom.mr;
  mr.geometry = grid;
  mr.voxels.resize(phantom.labels.voxels.size());
  for (std::size_t v = 0; v < mr.voxels.size(); ++v)
    mr.voxels[v] = static_cast<float>(level_of_label[phantom.labels.voxels[v]]);
  gaussian_blur(mr, parameters.psf_sigma_mm / parameters.spacing_mm);

  std::mt19937_64 image_rng(parameters.seed * 0xD1B54A32D192ED03ULL + 7);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  double bias_phase[3], bias_weight[3];
  for (int a = 0; a < 3; ++a) {
    bias_phase[a] = 2 * pi * uniform(image_rng);
    bias_weight[a] = 0.5 + 0.5 * uniform(image_rng);
  }
  const double weight_sum = bias_weight[0] + bias_weight[1] + bias_weight[2];
  std::normal_distribution<double> noise(0.0, 1.0);
  for (std::int64_t k = 0; k < grid.dims[2]; ++k)
    for (std::int64_t j = 0; j < grid.dims[1]; ++j)
      for (std::int64_t i = 0; i < grid.dims[0]; ++i) {
        const Eigen::Vector3d p = grid.world_point(i, j, k);
        double field = 0;
        for (int a = 0; a < 3; ++a) {
          const double extent = geo.box_max_mm[a] - geo.box_min_mm[a];
          field += bias_weight[a] * std::sin(pi * p[a] / extent + bias_phase[a]);
        }
        const double bias = 1.0 + parameters.bias_field_amplitude * field / weight_sum;
        const double signal = mr.at(i, j, k) * bias;
        const double real = signal + parameters.noise_sigma * noise(image_rng);
        const double imaginary = parameters.noise_sigma * noise(image_rng);
        mr.at(i, j, k) = static_cast<float>(std::sqrt(real * real + imaginary * imaginary));
      }
}

}  // namespace

Phantom generate_phantom(const PhantomParameters& parameters, const OrganIds& organ_ids) {
  validate(parameters);
  Phantom phantom;
  phantom.parameters = parameters;
  std::mt19937_64 shape_rng(parameters.seed * 0x9E3779B97F4A7C15ULL + 1);
  const Anatomy anatomy(parameters, shape_rng);
  const PelvicTilt tilt(anatomy, parameters.pelvic_tilt_deg);
  make_grid(parameters, phantom);
  paint_labels(anatomy, tilt, organ_ids, phantom);
  derive_geometry(anatomy, tilt, parameters.spacing_mm, phantom.geometry);
  phantom.markers = place_markers(anatomy, tilt);
  synthesize_mr(parameters, organ_ids, phantom);
  return phantom;
}

}  // namespace prostasim::segmentation
