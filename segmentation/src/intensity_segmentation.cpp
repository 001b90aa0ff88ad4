#include "prostasim/segmentation/intensity_segmentation.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/nifti_io.hpp"
#include "prostasim/segmentation/label_ops.hpp"

namespace prostasim::segmentation {
namespace {

std::vector<float> median_filter(const IntensityImage& image, int radius) {
  const ImageGeometry& g = image.geometry;
  if (radius <= 0) return image.voxels;
  std::vector<float> out(image.voxels.size());
  std::vector<float> window;
  window.reserve(static_cast<std::size_t>((2 * radius + 1) * (2 * radius + 1) * (2 * radius + 1)));
  for (std::int64_t k = 0; k < g.dims[2]; ++k)
    for (std::int64_t j = 0; j < g.dims[1]; ++j)
      for (std::int64_t i = 0; i < g.dims[0]; ++i) {
        window.clear();
        for (std::int64_t dk = std::max<std::int64_t>(0, k - radius); dk <= std::min(g.dims[2] - 1, k + radius); ++dk)
          for (std::int64_t dj = std::max<std::int64_t>(0, j - radius); dj <= std::min(g.dims[1] - 1, j + radius); ++dj)
            for (std::int64_t di = std::max<std::int64_t>(0, i - radius); di <= std::min(g.dims[0] - 1, i + radius); ++di)
              window.push_back(image.voxels[g.index(di, dj, dk)]);
        auto middle = window.begin() + static_cast<std::ptrdiff_t>(window.size() / 2);
        std::nth_element(window.begin(), middle, window.end());
        out[g.index(i, j, k)] = *middle;
      }
  return out;
}

struct IntensityClass {
  double prior = 0;
  double mean = 0;
  std::vector<std::string> members;
  std::string name() const {
    std::string n;
    for (const auto& m : members) n += (n.empty() ? "" : "+") + m;
    return n;
  }
};

// Monomials u^a v^b w^c with a + b + c <= degree, coordinates scaled to [-1, 1].
std::vector<std::array<int, 3>> monomials(int degree) {
  std::vector<std::array<int, 3>> terms;
  for (int a = 0; a <= degree; ++a)
    for (int b = 0; a + b <= degree; ++b)
      for (int c = 0; a + b + c <= degree; ++c) terms.push_back({a, b, c});
  return terms;
}

}  // namespace

IntensityAtlas IntensityAtlas::from_phantom_json(const nlohmann::json& json, const std::string& source) {
  IntensityAtlas atlas;
  try {
    for (const auto& [organ, point] : json.at("geometry").at("seed_points_mm").items())
      atlas.seed_points_mm[organ] = Eigen::Vector3d(point.at(0).get<double>(), point.at(1).get<double>(),
                                                    point.at(2).get<double>());
    for (const auto& [organ, level] : json.at("parameters").at("intensity").items())
      atlas.intensity[organ] = level.get<double>();
  } catch (const nlohmann::json::exception& e) {
    throw pipeline::InputError(fmt::format("{}: not a phantom description with seed points and intensities "
                                 "({})",
                                 source, e.what()));
  }
  PROSTASIM_CHECK(!atlas.seed_points_mm.empty() && !atlas.intensity.empty(), pipeline::InputError,
                  fmt::format("{}: no seed points or intensities", source));
  return atlas;
}

nlohmann::json IntensitySegmentationReport::to_json() const {
  return {{"class_means", class_means},
          {"bias_field_min", bias_field_min},
          {"bias_field_max", bias_field_max},
          {"seed_component_voxels", seed_component_voxels},
          {"boundary_voxels_claimed", boundary_voxels_claimed}};
}

LabelImage segment_intensity_image(const IntensityImage& image, const OrganTable& organs,
                                   const IntensityAtlas& atlas,
                                   const IntensitySegmentationOptions& options,
                                   IntensitySegmentationReport& report) {
  const ImageGeometry& g = image.geometry;
  const std::int64_t n = g.voxel_count();
  const Organ* adipose = organs.find_by_name("adipose");
  PROSTASIM_CHECK(adipose != nullptr, pipeline::InputError, "the organ table has no adipose (surrounding tissue)");
  PROSTASIM_CHECK(atlas.intensity.count("adipose"), pipeline::InputError, "the atlas has no adipose intensity");

  // 1. Denoise.
  const std::vector<float> filtered = median_filter(image, options.median_radius_voxels);

  // 2. Classes: organs with the same expected intensity share one (the bones, say).
  std::vector<IntensityClass> classes;
  std::map<std::string, int> class_of_organ;
  auto add_member = [&](const std::string& name, double level) {
    for (std::size_t c = 0; c < classes.size(); ++c)
      if (classes[c].prior == level) {
        classes[c].members.push_back(name);
        class_of_organ[name] = static_cast<int>(c);
        return;
      }
    classes.push_back({level, level, {name}});
    class_of_organ[name] = static_cast<int>(classes.size()) - 1;
  };
  if (atlas.intensity.count("outside")) add_member("outside", atlas.intensity.at("outside"));
  for (const Organ& organ : organs.organs()) {
    const auto it = atlas.intensity.find(organ.name);
    if (it != atlas.intensity.end()) add_member(organ.name, it->second);
  }
  const int adipose_class = class_of_organ.at("adipose");

  std::vector<std::uint8_t> class_of_voxel(static_cast<std::size_t>(n), 0);
  std::vector<float> corrected = filtered;
  std::vector<float> field(static_cast<std::size_t>(n), 1.0f);
  const auto terms = monomials(options.bias_polynomial_degree);
  auto scaled = [&](std::int64_t index, int axis) {
    return g.dims[axis] > 1 ? 2.0 * index / (g.dims[axis] - 1) - 1.0 : 0.0;
  };
  // Powers of the scaled coordinates per axis, so evaluating the field costs no pow() per voxel.
  const int degree = options.bias_polynomial_degree;
  std::array<std::vector<double>, 3> powers;
  for (int axis = 0; axis < 3; ++axis) {
    powers[axis].resize(static_cast<std::size_t>(g.dims[axis] * (degree + 1)));
    for (std::int64_t index = 0; index < g.dims[axis]; ++index)
      for (int e = 0; e <= degree; ++e)
        powers[axis][index * (degree + 1) + e] = std::pow(scaled(index, axis), e);
  }
  auto monomial = [&](std::size_t t, std::int64_t i, std::int64_t j, std::int64_t k) {
    return powers[0][i * (degree + 1) + terms[t][0]] * powers[1][j * (degree + 1) + terms[t][1]] *
           powers[2][k * (degree + 1) + terms[t][2]];
  };
  auto classify = [&] {
    for (std::int64_t v = 0; v < n; ++v) {
      int best = 0;
      double best_distance = 1e300;
      for (std::size_t c = 0; c < classes.size(); ++c) {
        const double d = std::abs(corrected[v] - classes[c].mean);
        if (d < best_distance) {
          best_distance = d;
          best = static_cast<int>(c);
        }
      }
      class_of_voxel[v] = static_cast<std::uint8_t>(best);
    }
  };
  for (int iteration = 0; iteration < options.iterations; ++iteration) {
    classify();
    // Bias field from the surrounding tissue (everywhere, one tissue): log(I / mean) polynomial.
    const int stride = 2;
    std::vector<std::array<std::int64_t, 3>> samples;
    std::vector<double> log_ratio;
    for (std::int64_t k = 0; k < g.dims[2]; k += stride)
      for (std::int64_t j = 0; j < g.dims[1]; j += stride)
        for (std::int64_t i = 0; i < g.dims[0]; i += stride) {
          const std::int64_t v = g.index(i, j, k);
          if (class_of_voxel[v] != adipose_class || filtered[v] <= 0) continue;
          samples.push_back({i, j, k});
          log_ratio.push_back(std::log(filtered[v] / classes[adipose_class].mean));
        }
    if (samples.size() > terms.size() * 10) {
      Eigen::MatrixXd normal = Eigen::MatrixXd::Zero(terms.size(), terms.size());
      Eigen::VectorXd rhs = Eigen::VectorXd::Zero(terms.size());
      Eigen::VectorXd row(terms.size());
      for (std::size_t s = 0; s < samples.size(); ++s) {
        for (std::size_t t = 0; t < terms.size(); ++t)
          row[t] = monomial(t, samples[s][0], samples[s][1], samples[s][2]);
        normal.selfadjointView<Eigen::Lower>().rankUpdate(row);
        rhs += row * log_ratio[s];
      }
      normal = normal.selfadjointView<Eigen::Lower>();
      const Eigen::VectorXd coefficients = normal.ldlt().solve(rhs);
      report.bias_field_min = 1e300;
      report.bias_field_max = -1e300;
      for (std::int64_t k = 0; k < g.dims[2]; ++k)
        for (std::int64_t j = 0; j < g.dims[1]; ++j)
          for (std::int64_t i = 0; i < g.dims[0]; ++i) {
            double value = 0;
            for (std::size_t t = 0; t < terms.size(); ++t) value += coefficients[t] * monomial(t, i, j, k);
            const double f = std::exp(value);
            const std::int64_t v = g.index(i, j, k);
            field[v] = static_cast<float>(f);
            corrected[v] = static_cast<float>(filtered[v] / f);
            report.bias_field_min = std::min(report.bias_field_min, f);
            report.bias_field_max = std::max(report.bias_field_max, f);
          }
    }
    // Class means from the corrected image (a class that lost every voxel keeps its mean).
    classify();
    std::vector<double> sum(classes.size(), 0.0);
    std::vector<std::int64_t> count(classes.size(), 0);
    for (std::int64_t v = 0; v < n; ++v) {
      sum[class_of_voxel[v]] += corrected[v];
      ++count[class_of_voxel[v]];
    }
    for (std::size_t c = 0; c < classes.size(); ++c)
      if (count[c] > 0) classes[c].mean = sum[c] / count[c];
  }
  classify();
  for (const auto& c : classes) report.class_means[c.name()] = c.mean;

  // 3. Organs: the component of their class that holds their seed.
  std::map<int, Components> components_of_class;
  auto components = [&](int c) -> const Components& {
    auto it = components_of_class.find(c);
    if (it == components_of_class.end()) {
      std::vector<bool> member(static_cast<std::size_t>(n));
      for (std::int64_t v = 0; v < n; ++v) member[v] = class_of_voxel[v] == c;
      it = components_of_class.emplace(c, connected_components(g, member)).first;
    }
    return it->second;
  };
  const Eigen::Matrix4d world_to_voxel = g.voxel_to_world.inverse();
  // Component index of class `c` nearest to the seed (within 6 voxels), or -1.
  auto seed_component = [&](const Eigen::Vector3d& seed_mm, int c) -> std::int32_t {
    const Eigen::Vector4d s = world_to_voxel * Eigen::Vector4d(seed_mm.x(), seed_mm.y(), seed_mm.z(), 1.0);
    const std::int64_t si = std::llround(s.x()), sj = std::llround(s.y()), sk = std::llround(s.z());
    const Components& comps = components(c);
    std::int32_t best = -1;
    double best_distance = 1e300;
    constexpr int radius = 6;
    for (int dk = -radius; dk <= radius; ++dk)
      for (int dj = -radius; dj <= radius; ++dj)
        for (int di = -radius; di <= radius; ++di) {
          const std::int64_t i = si + di, j = sj + dj, k = sk + dk;
          if (i < 0 || j < 0 || k < 0 || i >= g.dims[0] || j >= g.dims[1] || k >= g.dims[2]) continue;
          const double d = di * di + dj * dj + dk * dk;
          const std::int32_t comp = comps.component_of_voxel[g.index(i, j, k)];
          if (comp >= 0 && d < best_distance) {
            best_distance = d;
            best = comp;
          }
        }
    return best;
  };

  LabelImage labels;
  labels.geometry = g;
  labels.voxels.assign(static_cast<std::size_t>(n), adipose->id);
  for (const Organ& organ : organs.organs()) {
    if (organ.id == adipose->id || !class_of_organ.count(organ.name) || !atlas.seed_points_mm.count(organ.name))
      continue;
    const int c = class_of_organ.at(organ.name);
    const std::int32_t comp = seed_component(atlas.seed_points_mm.at(organ.name), c);
    report.seed_component_voxels[organ.name] = comp >= 0 ? components(c).sizes[comp] : 0;
    if (comp < 0) continue;
    const Components& comps = components(c);
    for (std::int64_t v = 0; v < n; ++v)
      if (comps.component_of_voxel[v] == comp) labels.voxels[v] = organ.id;
  }
  // Boundary voxels whose intensity mixes two tissues (partial volume, the median at a thin wall)
  // fall into a neighbouring class and miss their organ's component: let every organ claim such
  // voxels (not surrounding tissue, not the dark outside class) up to `grow` voxels deep.
  {
    constexpr int grow = 2;
    const int outside_class = class_of_organ.count("outside") ? class_of_organ.at("outside") : -1;
    auto claimable = [&](std::int64_t v) {
      return labels.voxels[v] == adipose->id && class_of_voxel[v] != adipose_class &&
             class_of_voxel[v] != outside_class;
    };
    std::vector<std::int64_t> front;
    for (std::int64_t v = 0; v < n; ++v)
      if (labels.voxels[v] != adipose->id && labels.voxels[v] != 0) front.push_back(v);
    std::int64_t grown = 0;
    for (int depth = 0; depth < grow && !front.empty(); ++depth) {
      std::vector<std::int64_t> next;
      for (const std::int64_t v : front) {
        const std::int64_t i = v % g.dims[0], j = (v / g.dims[0]) % g.dims[1], k = v / (g.dims[0] * g.dims[1]);
        const std::int64_t neighbours[6][3] = {{i - 1, j, k}, {i + 1, j, k}, {i, j - 1, k},
                                               {i, j + 1, k}, {i, j, k - 1}, {i, j, k + 1}};
        for (const auto& nb : neighbours) {
          if (nb[0] < 0 || nb[1] < 0 || nb[2] < 0 || nb[0] >= g.dims[0] || nb[1] >= g.dims[1] ||
              nb[2] >= g.dims[2])
            continue;
          const std::int64_t w = g.index(nb[0], nb[1], nb[2]);
          if (!claimable(w)) continue;
          labels.voxels[w] = labels.voxels[v];
          next.push_back(w);
          ++grown;
        }
      }
      front.swap(next);
    }
    report.boundary_voxels_claimed = grown;
  }

  // Outside: the dark class where it touches the image border, and the rectal lumen.
  if (class_of_organ.count("outside")) {
    const int c = class_of_organ.at("outside");
    const Components& comps = components(c);
    std::vector<bool> outside(comps.sizes.size(), false);
    for (std::int64_t k = 0; k < g.dims[2]; ++k)
      for (std::int64_t j = 0; j < g.dims[1]; ++j)
        for (std::int64_t i = 0; i < g.dims[0]; ++i) {
          const bool border = i == 0 || j == 0 || k == 0 || i == g.dims[0] - 1 ||
                              j == g.dims[1] - 1 || k == g.dims[2] - 1;
          const std::int32_t comp = comps.component_of_voxel[g.index(i, j, k)];
          if (border && comp >= 0) outside[comp] = true;
        }
    if (atlas.seed_points_mm.count("rectal_lumen")) {
      const std::int32_t lumen = seed_component(atlas.seed_points_mm.at("rectal_lumen"), c);
      report.seed_component_voxels["rectal_lumen"] = lumen >= 0 ? comps.sizes[lumen] : 0;
      if (lumen >= 0) outside[lumen] = true;
    }
    for (std::int64_t v = 0; v < n; ++v) {
      const std::int32_t comp = comps.component_of_voxel[v];
      if (comp >= 0 && outside[comp]) labels.voxels[v] = 0;
    }
  }
  return labels;
}

LabelImage segment_mr_image(const std::filesystem::path& mr_path, const std::filesystem::path& phantom_json_path,
                            const OrganTable& organs, nlohmann::json& report) {
  const IntensityImage mr = read_intensity_image(mr_path);
  PROSTASIM_CHECK(std::filesystem::exists(phantom_json_path), pipeline::InputError,
                  fmt::format("{}: not found; the intensity path needs seeds and intensities (--phantom-json)",
                              phantom_json_path.string()));
  const IntensityAtlas atlas =
      IntensityAtlas::from_phantom_json(pipeline::read_json_file(phantom_json_path), phantom_json_path.string());
  IntensitySegmentationReport intensity_report;
  LabelImage labels = segment_intensity_image(mr, organs, atlas, IntensitySegmentationOptions{}, intensity_report);
  report["intensity_segmentation"] = intensity_report.to_json();
  return labels;
}

}  // namespace prostasim::segmentation
