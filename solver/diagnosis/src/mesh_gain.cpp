#include "prostasim/diagnosis/mesh_gain.hpp"

#include <cmath>
#include <iostream>
#include <limits>

#include <Eigen/Cholesky>
#include <fmt/format.h>

#include "model_floor_meshes.hpp"
#include "prostasim/diagnosis/effect_library.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/hashing.hpp"
#include "prostasim/pipeline/timing.hpp"

namespace fs = std::filesystem;

namespace prostasim::diagnosis {

double sensitivity_gain(const Eigen::VectorXd& s, const Eigen::VectorXd& r, const Eigen::VectorXd& sigma,
                        const Eigen::MatrixXd& modes) {
  PROSTASIM_CHECK(s.size() == r.size() && s.size() == sigma.size() && (modes.size() == 0 || modes.rows() == s.size()),
                  pipeline::InternalError, "sensitivity_gain: the sensitivities, sigma and modes differ in rows");
  // C^-1 s by Woodbury: D^-1 s - D^-1 M (I + M^T D^-1 M)^-1 M^T D^-1 s, D = diag(sigma^2).
  const Eigen::VectorXd w = sigma.array().square().inverse().matrix();
  Eigen::VectorXd c_inv_s = w.cwiseProduct(s);
  if (modes.size() > 0) {
    const Eigen::MatrixXd wm = w.asDiagonal() * modes;
    const Eigen::MatrixXd k = Eigen::MatrixXd::Identity(modes.cols(), modes.cols()) + modes.transpose() * wm;
    c_inv_s -= wm * k.ldlt().solve(modes.transpose() * c_inv_s);
  }
  const double ss = c_inv_s.dot(s);
  if (!(ss > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  return c_inv_s.dot(r) / ss;
}

double value_on_refined_scale(const EffectParameter& p, double fitted, double gain) {
  if (!(gain > 0.0)) return fitted;
  if (p.lower > 0.0 && p.null_value > 0.0 && fitted > 0.0)
    return p.null_value * std::exp(std::log(fitted / p.null_value) / gain);
  return p.null_value + (fitted - p.null_value) / gain;
}

namespace {

// Refined mesh `mesh`'s prediction with `effects`, from its cache or run and kept there.
Eigen::VectorXd refined_prediction(const RefinedMesh& mesh, const EffectValues& effects, Eigen::Index rows,
                                   const PredictionWithEffects& predict) {
  nlohmann::json key = mesh.prediction_key;
  key["effects"] = effects;
  const fs::path cache = mesh.dir / fmt::format("effects_{}.json", pipeline::sha256_hex(key.dump()).substr(0, 16));
  if (fs::exists(cache)) {
    const nlohmann::json j = pipeline::read_json_file(cache);
    if (j.value("key", nlohmann::json()) == key) {
      Eigen::VectorXd r = vector_of(j.at("prediction"));
      if (r.size() == rows) {
        std::cout << fmt::format("mesh gain: the prediction from {} (made earlier)\n", cache.string());
        return r;
      }
    }
  }
  pipeline::Stopwatch run;
  Eigen::VectorXd r = predict(&*mesh.mesh.model, effects);
  pipeline::write_json_atomic(cache, {{"key", key}, {"prediction", vector_json(r)}});
  std::cout << fmt::format("mesh gain: prediction on refined mesh seed {} in {:.1f} s\n", mesh.seed, run.seconds());
  return r;
}

}  // namespace

std::vector<MeshGain> estimate_mesh_gains(const ModelFloorOptions& options, const std::string& model_path,
                                          const fs::path& out_dir, const ModelFloor& floor,
                                          const Observations& observations, const std::vector<EffectSpec>& candidates,
                                          const EffectValues& fitted, const PredictionWithEffects& predict,
                                          const nlohmann::json& key) {
  std::vector<MeshGain> gains;
  if (options.gain_meshes <= 0 || fitted.empty()) return gains;
  PROSTASIM_CHECK(floor.active && static_cast<int>(floor.refined_nulls.size()) >= options.gain_meshes,
                  pipeline::InternalError, "mesh gains: the floor has fewer refined null predictions than gain meshes");
  const Eigen::VectorXd sigma = floor.widen(observations).sigma;
  const Eigen::VectorXd model_null = floor.correct(floor.model_null);
  std::vector<RefinedMesh> meshes;
  for (int k = 0; k < options.gain_meshes; ++k) meshes.push_back(refined_mesh(options, model_path, out_dir, k, key));
  for (const auto& [effect, values] : fitted) {
    const EffectSpec& spec = find_effect(candidates, effect);
    for (std::size_t p = 0; p < spec.parameters.size() && p < values.size(); ++p) {
      const EffectValues probe = {{effect, one_step_from_null(spec, p)}};
      const Eigen::VectorXd s = floor.correct(predict(nullptr, probe)) - model_null;
      MeshGain g;
      g.effect = effect;
      g.parameter = spec.parameters[p].name;
      g.fitted_value = values[p];
      const EffectParameter& q = spec.parameters[p];
      // A parameter the data do not see at the null (a relaxation time at no relaxed fraction):
      // no gain, the value as fitted, and no refined run.
      if (std::isnan(sensitivity_gain(s, s, sigma, floor.modes))) {
        g.gain = g.gain_sd = std::numeric_limits<double>::quiet_NaN();
        g.refined_value = g.refined_value_low = g.refined_value_high = g.fitted_value;
        std::cout << fmt::format("mesh gain: {} {} has no sensitivity at the null; kept as fitted\n", effect, q.name);
        gains.push_back(std::move(g));
        continue;
      }
      for (std::size_t k = 0; k < meshes.size(); ++k) {
        const Eigen::VectorXd r = refined_prediction(meshes[k], probe, s.size(), predict) - floor.refined_nulls[k];
        g.gains.push_back(sensitivity_gain(s, r, sigma, floor.modes));
      }
      double sum = 0.0, sq = 0.0;
      for (double x : g.gains) sum += x;
      g.gain = sum / static_cast<double>(g.gains.size());
      for (double x : g.gains) sq += (x - g.gain) * (x - g.gain);
      g.gain_sd = g.gains.size() > 1 ? std::sqrt(sq / static_cast<double>(g.gains.size() - 1)) : 0.0;
      g.refined_value = value_on_refined_scale(q, g.fitted_value, g.gain);
      g.refined_value_low = value_on_refined_scale(q, g.fitted_value, g.gain + g.gain_sd);
      g.refined_value_high = value_on_refined_scale(q, g.fitted_value, g.gain - g.gain_sd);
      if (g.refined_value_low > g.refined_value_high) std::swap(g.refined_value_low, g.refined_value_high);
      gains.push_back(std::move(g));
    }
  }
  return gains;
}

nlohmann::json to_json(const std::vector<MeshGain>& gains) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& g : gains)
    j.push_back({{"effect", g.effect},
                 {"parameter", g.parameter},
                 {"fitted_value", g.fitted_value},
                 {"gains", g.gains},
                 {"gain", g.gain},
                 {"gain_sd", g.gain_sd},
                 {"refined_value", g.refined_value},
                 {"refined_value_low", g.refined_value_low},
                 {"refined_value_high", g.refined_value_high}});
  return j;
}

std::string mesh_gain_story(const nlohmann::json& gains) {
  if (gains.empty()) return {};
  std::string s = "\nMagnitudes on the refined meshes' scale (each parameter's sensitivity there over the model's):\n";
  for (const auto& g : gains) {
    if (g.at("gains").empty()) {
      s += fmt::format("   {} {}: {:.4g}, as fitted (no sensitivity at the null, no gain)\n", g.at("effect").get<std::string>(),
                       g.at("parameter").get<std::string>(), g.at("fitted_value").get<double>());
      continue;
    }
    s += fmt::format("   {} {}: {:.4g} on the model's mesh; {:.4g} on the refined meshes' scale (gain {:.3f}",
                     g.at("effect").get<std::string>(), g.at("parameter").get<std::string>(),
                     g.at("fitted_value").get<double>(), g.at("refined_value").get<double>(), g.at("gain").get<double>());
    if (g.at("gains").size() > 1)
      s += fmt::format(" +- {:.3f} over {} meshes: {:.4g} to {:.4g}", g.at("gain_sd").get<double>(), g.at("gains").size(),
                       g.at("refined_value_low").get<double>(), g.at("refined_value_high").get<double>());
    else
      s += ", one mesh";
    s += ")\n";
  }
  return s;
}

}  // namespace prostasim::diagnosis
