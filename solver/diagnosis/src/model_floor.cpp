#include "prostasim/diagnosis/model_floor.hpp"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <set>
#include <utility>

#include <fmt/format.h>

#include "model_floor_meshes.hpp"
#include "model_floor_modes.hpp"
#include "prostasim/diagnosis/truth_model.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/hashing.hpp"
#include "prostasim/pipeline/timing.hpp"

namespace fs = std::filesystem;

namespace prostasim::diagnosis {

void validate(const ModelFloorOptions& o) {
  PROSTASIM_CHECK(o.mode == "refined" || o.mode == "none", pipeline::UsageError,
                  fmt::format("--model-floor \"{}\": give refined or none", o.mode));
  PROSTASIM_CHECK(o.correction == "ratio" || o.correction == "offset", pipeline::UsageError,
                  fmt::format("--model-floor-correction \"{}\": give ratio or offset", o.correction));
  // Up to 32: the modal floor's covariance along a candidate's direction needs about a dozen mesh
  // draws (docs/benchmarks/diagnosis.md, "How many refined meshes"); each costs one meshing and one
  // null run, once per case.
  PROSTASIM_CHECK(o.meshes >= 1 && o.meshes <= 32, pipeline::UsageError, "--model-floor-meshes must lie in 1..32");
  PROSTASIM_CHECK(o.tet_ratio >= 3.0, pipeline::UsageError,
                  fmt::format("--model-floor-tet-ratio {} must be >= 3", o.tet_ratio));
  PROSTASIM_CHECK(o.cell_size_mm >= 0.0, pipeline::UsageError,
                  fmt::format("--model-floor-cell-size-mm {} must be >= 0 (0: searched for the target count)", o.cell_size_mm));
  PROSTASIM_CHECK(o.unknown_fraction >= 0.0 && o.unknown_fraction <= 1.0, pipeline::UsageError,
                  "--model-floor-unknown-fraction must lie in [0, 1]");
  PROSTASIM_CHECK(o.form == "diagonal" || o.form == "modal", pipeline::UsageError,
                  fmt::format("--model-floor-form \"{}\": give modal or diagonal", o.form));
  PROSTASIM_CHECK(o.form != "modal" || o.mode != "refined" || o.meshes >= 3, pipeline::UsageError,
                  "--model-floor-form modal needs --model-floor-meshes >= 3 (the remainder is calibrated by leaving "
                  "each refined mesh out)");
  PROSTASIM_CHECK(o.remainder == "largest" || o.remainder == "mean", pipeline::UsageError,
                  fmt::format("--model-floor-remainder \"{}\": give largest or mean", o.remainder));
  PROSTASIM_CHECK(!o.along_candidates || o.form == "modal", pipeline::UsageError,
                  "--model-floor-along-candidates needs --model-floor-form modal");
  PROSTASIM_CHECK(o.gain_meshes >= 0 && o.gain_meshes <= o.meshes, pipeline::UsageError,
                  fmt::format("--model-floor-gain-meshes {} must lie in 0..--model-floor-meshes ({})", o.gain_meshes, o.meshes));
  PROSTASIM_CHECK(o.gain_meshes == 0 || o.mode == "refined", pipeline::UsageError,
                  "--model-floor-gain-meshes needs --model-floor refined");
  PROSTASIM_CHECK(o.along_size == "mean" || o.along_size == "largest", pipeline::UsageError,
                  fmt::format("--model-floor-along-size \"{}\": give mean or largest", o.along_size));
}

Eigen::VectorXd ModelFloor::correct(const Eigen::VectorXd& prediction) const {
  if (!active) return prediction;
  return scale.cwiseProduct(prediction) + offset;
}

Observations ModelFloor::widen(const Observations& observations) const {
  Observations o = observations;
  if (active) o.sigma = (o.sigma.array().square() + sigma.array().square()).sqrt().matrix();
  return o;
}

Eigen::VectorXd ModelFloor::predict(const Eigen::VectorXd& prediction) const {
  const Eigen::VectorXd corrected = correct(prediction);
  if (!modal()) return corrected;
  const Eigen::VectorXd a = mode_gain * (observed - corrected);
  Eigen::VectorXd out(corrected.size() + a.size());
  out << corrected + modes * a, a;
  return out;
}

Observations ModelFloor::with_mode_rows(const Observations& observations) const {
  if (!modal()) return observations;
  Observations o = observations;
  const Eigen::Index n = o.values.size(), k = modes.cols();
  const int group = o.group.empty() ? -1 : *std::min_element(o.group.begin(), o.group.end()) - 1;
  o.values.conservativeResize(n + k);
  o.sigma.conservativeResize(n + k);
  if (o.channel.empty()) o.channel.assign(static_cast<std::size_t>(n), "all");
  if (o.labels.size() < static_cast<std::size_t>(n)) o.labels.resize(static_cast<std::size_t>(n));
  PROSTASIM_CHECK(fitted_share.size() == n + k && o.fitted_share.size() == 0, pipeline::InternalError,
                  "with_mode_rows: the floor's degree-of-freedom shares do not fit these observations");
  o.fitted_share = fitted_share;
  o.prior.assign(static_cast<std::size_t>(n), false);
  for (Eigen::Index j = 0; j < k; ++j) {
    o.values[n + j] = 0.0;
    o.sigma[n + j] = 1.0;
    o.group.push_back(group);
    o.prior.push_back(true);
    o.channel.emplace_back("model_floor_modes");
    o.labels.push_back(fmt::format("model floor mode {} (prior sd)", mode_names[static_cast<std::size_t>(j)]));
  }
  return o;
}

std::string floor_channel_of(const Observations& o, Eigen::Index i) {
  return o.channel.empty() ? std::string("all") : o.channel[static_cast<std::size_t>(i)];
}

namespace {

std::string channel_of(const Observations& o, Eigen::Index i) { return floor_channel_of(o, i); }

// Per channel: RMS over its rows of v / sigma.
std::map<std::string, double> channel_rms_over(const Observations& o, const Eigen::VectorXd& v, const Eigen::VectorXd& sigma) {
  std::map<std::string, std::pair<double, int>> sums;
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    auto& s = sums[channel_of(o, i)];
    s.first += std::pow(v[i] / sigma[i], 2);
    ++s.second;
  }
  std::map<std::string, double> rms;
  for (const auto& [channel, s] : sums) rms[channel] = std::sqrt(s.first / std::max(1, s.second));
  return rms;
}

}  // namespace

namespace {

using GroupKey = std::pair<std::string, int>;
GroupKey group_of(const Observations& o, Eigen::Index i) {
  return {channel_of(o, i), o.group.empty() ? 0 : o.group[static_cast<std::size_t>(i)]};
}

Eigen::VectorXd mean_of(const std::vector<const Eigen::VectorXd*>& refined) {
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(refined.front()->size());
  for (const auto* r : refined) mean += *r / static_cast<double>(refined.size());
  return mean;
}

// What a correction by the mean of `refined` does not know, per row (variance): the scatter of
// the refined predictions between their seeds (sample variance times 1 + 1/meshes: the data's
// own discretisation is one more draw), averaged over the row's group and channel (a marker, a
// fifth of the force record: a row where the seeds agree by chance keeps its group's scatter),
// plus unknown_fraction^2 d^2 for the refined meshes' own error. Measured on the coarse phantom
// (seven seeds at 3.5x): the scatter is not proportional to d or to the displacement row by row,
// and a group's mean covers a left-out seed's miss best. `scatter_sums` receives per channel
// (sum of scatter variances, sum of d^2).
Eigen::VectorXd floor_variance(const Observations& o, const Eigen::VectorXd& model_null,
                               const std::vector<const Eigen::VectorXd*>& refined, double unknown_fraction,
                               std::map<std::string, std::pair<double, double>>* scatter_sums = nullptr) {
  const Eigen::Index n = model_null.size();
  const Eigen::VectorXd mean = mean_of(refined);
  const Eigen::VectorXd d = mean - model_null;
  const double m = static_cast<double>(refined.size());
  std::map<GroupKey, std::pair<double, int>> groups;  // (sum of scatter variances, rows)
  for (Eigen::Index i = 0; i < n; ++i) {
    double variance = 0.0;
    if (refined.size() > 1) {
      for (const auto* r : refined) variance += std::pow((*r)[i] - mean[i], 2) / (m - 1.0);
      variance *= 1.0 + 1.0 / m;
    }
    auto& g = groups[group_of(o, i)];
    g.first += variance;
    ++g.second;
    if (scatter_sums) {
      (*scatter_sums)[channel_of(o, i)].first += variance;
      (*scatter_sums)[channel_of(o, i)].second += d[i] * d[i];
    }
  }
  Eigen::VectorXd v(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto& g = groups[group_of(o, i)];
    v[i] = g.first / g.second + unknown_fraction * unknown_fraction * d[i] * d[i];
  }
  return v;
}

}  // namespace

ModelFloor make_model_floor(const Observations& o, const Eigen::VectorXd& model_null,
                            const std::vector<Eigen::VectorXd>& refined, const ModelFloorSettings& s) {
  const Eigen::Index n = o.values.size();
  PROSTASIM_CHECK(!refined.empty() && model_null.size() == n, pipeline::InternalError,
                  "model floor: predictions and observations differ in size");
  std::vector<const Eigen::VectorXd*> all;
  for (const auto& r : refined) {
    PROSTASIM_CHECK(r.size() == n, pipeline::InternalError, "model floor: a refined prediction differs in size");
    all.push_back(&r);
  }
  ModelFloor f;
  f.active = true;
  f.model_null = model_null;
  f.refined_mean = mean_of(all);
  f.difference = f.refined_mean - model_null;
  f.scale = Eigen::VectorXd::Ones(n);
  f.offset = f.difference;
  const std::set<std::string> ratio(s.ratio_channels.begin(), s.ratio_channels.end());
  int ratio_rows = 0;
  double ratio_min = 0.0, ratio_max = 0.0;
  for (Eigen::Index i = 0; i < n; ++i)
    if (ratio.count(channel_of(o, i)) && std::abs(model_null[i]) >= s.ratio_min_over_sigma * o.sigma[i]) {
      f.scale[i] = f.refined_mean[i] / model_null[i];
      f.offset[i] = 0.0;
      ratio_min = ratio_rows == 0 ? f.scale[i] : std::min(ratio_min, f.scale[i]);
      ratio_max = ratio_rows == 0 ? f.scale[i] : std::max(ratio_max, f.scale[i]);
      ++ratio_rows;
    }
  std::map<std::string, std::pair<double, double>> scatter;
  const Eigen::VectorXd variance = floor_variance(o, model_null, all, s.unknown_fraction, &scatter);
  // The discretisation error is one smooth field over all rows, not independent per row, so a
  // variance estimated from a few seeds can be far off for the data's own mesh. Calibrated on
  // the refined meshes themselves (three or more): each one, predicted by the mean of the others
  // with the others' variance, must lie within it; per channel the largest ratio of the squared
  // miss to the variance over the meshes (at least 1) scales the variance.
  std::map<std::string, double> inflation;
  if (refined.size() >= 3)
    for (std::size_t j = 0; j < refined.size(); ++j) {
      std::vector<const Eigen::VectorXd*> others;
      for (std::size_t k = 0; k < refined.size(); ++k)
        if (k != j) others.push_back(&refined[k]);
      const Eigen::VectorXd v = floor_variance(o, model_null, others, s.unknown_fraction);
      const Eigen::VectorXd miss = refined[j] - mean_of(others);
      std::map<std::string, std::pair<double, double>> sums;
      for (Eigen::Index i = 0; i < n; ++i) {
        sums[channel_of(o, i)].first += miss[i] * miss[i];
        sums[channel_of(o, i)].second += v[i];
      }
      for (const auto& [channel, sum] : sums)
        if (sum.second > 0.0) inflation[channel] = std::max(inflation.count(channel) ? inflation[channel] : 1.0, sum.first / sum.second);
    }
  f.sigma.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto it = inflation.find(channel_of(o, i));
    f.sigma[i] = std::sqrt(variance[i] * (it == inflation.end() ? 1.0 : it->second));
  }
  nlohmann::json channels = nlohmann::json::object();
  const auto d_rms = channel_rms_over(o, f.difference, o.sigma);
  const auto sigma_rms = channel_rms_over(o, f.sigma, o.sigma);
  for (const auto& [channel, rms] : d_rms) {
    const auto& sc = scatter[channel];
    const auto it = inflation.find(channel);
    channels[channel] = {{"difference_rms_over_noise", rms},
                         {"floor_sigma_rms_over_noise", sigma_rms.at(channel)},
                         {"seed_scatter_over_difference", sc.second > 0 ? std::sqrt(sc.first / sc.second) : 0.0},
                         {"leave_one_out_variance_scale", it == inflation.end() ? 1.0 : it->second},
                         {"corrected_by", ratio.count(channel) ? "ratio" : "offset"}};
  }
  f.record = {{"channels", channels}, {"ratio_rows", ratio_rows}, {"refined_meshes", refined.size()},
              {"unknown_fraction", s.unknown_fraction}};
  if (ratio_rows > 0) f.record.update({{"ratio_min", ratio_min}, {"ratio_max", ratio_max}});
  f.settings = s;
  f.refined_nulls = refined;
  if (s.form == "modal") make_modal_floor(f, o, refined, s);
  return f;
}

fs::path floor_cache_dir(const ModelFloorOptions& options, const fs::path& out_dir) {
  return options.dir.empty() ? out_dir / "model_floor" : fs::path(options.dir);
}

RefinedMesh refined_mesh(const ModelFloorOptions& options, const std::string& model_path, const fs::path& out_dir, int k,
                         const nlohmann::json& key) {
  const fs::path dir = floor_cache_dir(options, out_dir);
  const long long first_seed = options.seed >= 0 ? options.seed : model_mesh_seed(model_path) + 100;
  TruthOptions t;
  t.kind = "fine-mesh";
  t.labels = options.labels;
  t.tet_ratio = options.tet_ratio;
  t.seed = first_seed + k;
  t.cell_size_mm = options.cell_size_mm;
  t.mesh_dir = (dir / fmt::format("mesh_seed{}", t.seed)).string();
  std::cout << fmt::format("model floor: refined mesh {} of {} (seed {})\n", k + 1, options.meshes, t.seed);
  RefinedMesh r{make_truth_model(t, model_path, dir), {}, t.mesh_dir, t.seed};
  r.prediction_key = {{"experiment", key},
                      {"model_sha256", pipeline::sha256_file_hex(model_path)},
                      {"refined_mesh_sha256", r.mesh.record.at("mesh_sha256")},
                      {"refined_model_sha256", pipeline::sha256_file_hex(r.mesh.record.at("model").get<std::string>())}};
  return r;
}

ModelFloor estimate_model_floor(const ModelFloorOptions& options, const std::string& model_path, const fs::path& out_dir,
                                const Observations& observations, const Eigen::VectorXd& model_null,
                                const NullPredictionOn& null_on, const nlohmann::json& key,
                                const ModelFloorSettings& settings) {
  validate(options);
  ModelFloor none;
  none.record = {{"mode", "none"}};
  if (options.mode == "none") return none;
  pipeline::Stopwatch watch;
  std::vector<Eigen::VectorXd> refined;
  nlohmann::json meshes = nlohmann::json::array();
  int cached = 0;
  for (int k = 0; k < options.meshes; ++k) {
    const RefinedMesh refined_k = refined_mesh(options, model_path, out_dir, k, key);
    const TruthModel& mesh = refined_k.mesh;
    const fs::path cache = refined_k.dir / fmt::format("null_{}.json", pipeline::sha256_hex(refined_k.prediction_key.dump()).substr(0, 16));
    const nlohmann::json& prediction_key = refined_k.prediction_key;
    Eigen::VectorXd r;
    if (fs::exists(cache)) {
      const nlohmann::json j = pipeline::read_json_file(cache);
      if (j.value("key", nlohmann::json()) == prediction_key) r = vector_of(j.at("null_prediction"));
    }
    if (r.size() == observations.values.size()) {
      ++cached;
      std::cout << fmt::format("model floor: its null prediction from {} (made earlier)\n", cache.string());
    } else {
      pipeline::Stopwatch run;
      r = null_on(*mesh.model);
      pipeline::write_json_atomic(cache, {{"key", prediction_key}, {"null_prediction", vector_json(r)}});
      std::cout << fmt::format("model floor: null prediction on {} tetrahedra in {:.1f} s\n",
                               mesh.record.at("mesh_tets").get<long long>(), run.seconds());
    }
    refined.push_back(std::move(r));
    meshes.push_back({{"seed", refined_k.seed},
                      {"tets", mesh.record.at("mesh_tets")},
                      {"nodes", mesh.record.at("mesh_nodes")},
                      {"mesh_sha256", mesh.record.at("mesh_sha256")},
                      {"model", mesh.record.at("model")},
                      {"labels", mesh.record.at("labels")}});
  }
  ModelFloor floor = make_model_floor(observations, model_null, refined, settings);
  floor.record.update({{"mode", "refined"},
                       {"correction", options.correction},
                       {"how", "the model's segmentation meshed again at tet_ratio x its tetrahedra with other seeds; "
                               "the null prediction there minus the model's, sampled as measured"},
                       {"tet_ratio", options.tet_ratio},
                       {"meshes", meshes},
                       {"cache_dir", floor_cache_dir(options, out_dir).string()},
                       {"cached_predictions", cached}});
  // Run time out of the hashed outputs' bytes: printed, not recorded.
  std::cout << fmt::format("model floor ready in {:.1f} s\n", watch.seconds());
  return floor;
}

void write_model_floor_csv(const fs::path& path, const Observations& o, const ModelFloor& f) {
  if (!f.active) return;
  std::vector<std::string> columns = {"row", "observation", "channel", "unit", "model_null", "refined_mean", "difference",
                                      "scale", "offset", "floor_sigma", "noise_sigma"};
  // The modal form: every mode's column (the row's unit per prior sd); floor_sigma is the remainder.
  for (const auto& name : f.mode_names) columns.push_back("mode_" + name);
  pipeline::CsvTable table(columns);
  for (Eigen::Index i = 0; i < o.values.size(); ++i) {
    const std::string channel = channel_of(o, i);
    using pipeline::format_number;
    std::vector<std::string> row = {std::to_string(i), o.labels.empty() ? std::string() : o.labels[static_cast<std::size_t>(i)],
                                    channel, channel == "force" ? "mN" : "mm", format_number(f.model_null[i]),
                                    format_number(f.refined_mean[i]), format_number(f.difference[i]), format_number(f.scale[i]),
                                    format_number(f.offset[i]), format_number(f.sigma[i]), format_number(o.sigma[i])};
    for (Eigen::Index k = 0; k < f.modes.cols(); ++k) row.push_back(format_number(f.modes(i, k)));
    table.add_row(row);
  }
  table.write(path);
}

nlohmann::json unexplained_residual(const Observations& noise_only, const Observations& widened,
                                    const Eigen::VectorXd& corrected_prediction, int fitted_parameters,
                                    double significance, bool with_floor) {
  const Eigen::VectorXd r = noise_only.values - corrected_prediction;
  const auto over_noise = channel_rms_over(noise_only, r, noise_only.sigma);
  const auto over_floor = channel_rms_over(widened, r, widened.sigma);
  nlohmann::json channels = nlohmann::json::object();
  for (const auto& [channel, rms] : over_noise)
    channels[channel] = {{"rms_over_noise", rms}, {"rms_over_noise_and_floor", over_floor.at(channel)}};
  std::map<int, std::pair<double, int>> groups;
  for (Eigen::Index i = 0; i < r.size(); ++i) {
    if (channel_of(widened, i) != "markers" || widened.group.empty()) continue;
    auto& g = groups[widened.group[static_cast<std::size_t>(i)]];
    g.first += std::pow(r[i] / widened.sigma[i], 2);
    ++g.second;
  }
  nlohmann::json markers = nlohmann::json::array();
  for (const auto& [id, g] : groups) markers.push_back({{"marker", id}, {"rms_over_noise_and_floor", std::sqrt(g.first / g.second)}});
  const double chi2 = r.cwiseQuotient(widened.sigma).squaredNorm();
  const int dof = static_cast<int>(std::lround(degrees_of_freedom(widened, fitted_parameters)));
  // As the diagnosis judged it: with a floor, per channel too.
  const double p = residual_p_value(r.cwiseQuotient(widened.sigma), widened, fitted_parameters, with_floor);
  const bool unexplained = p <= significance;
  std::string worst;
  double worst_rms = 0.0;
  for (const auto& [channel, rms] : over_floor)
    if (rms > worst_rms) worst_rms = rms, worst = channel;
  const std::string against = with_floor ? "noise + model floor" : "the noise (no model floor carried)";
  const std::string sentence =
      unexplained ? fmt::format("the model still misses something outside the library: after the last effect the "
                                "residual is above {} (chi-square {:.1f} on {} dof, p = {:.3g}; {} {:.2f} sigma RMS)",
                                against, chi2, dof, p, worst, worst_rms)
                  : fmt::format("after the last effect the residual is at {} (chi-square {:.1f} on {} dof, p = {:.3g})",
                                against, chi2, dof, p);
  return {{"channels", channels}, {"markers", markers}, {"chi_square", chi2}, {"degrees_of_freedom", dof},
          {"p_value", p}, {"unexplained", unexplained}, {"statement", sentence}};
}

}  // namespace prostasim::diagnosis
