#include "model_floor_modes.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include <Eigen/Cholesky>
#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::diagnosis {
namespace {

struct Modes {
  Eigen::MatrixXd columns;  // rows x modes, in the rows' units per prior sd
  std::vector<std::string> names;
};

// The modes of a set of refined null predictions (see make_model_floor in model_floor.hpp).
// Why these: measured on the nodal coarse phantom (four refined meshes, seeds 101-104, and four
// fine meshes of seeds 2-5), a left-out mesh's miss from the others' mean is 15-37 sigma RMS in
// the force; the others' deviations alone leave 1.6-9.7, with a scale per channel 1.0-4.1, with
// the difference too 0.8-3.9 (and the markers 0.57-0.76 against 0.78-1.52).
Modes floor_modes(const Observations& o, const Eigen::VectorXd& model_null, const std::vector<const Eigen::VectorXd*>& refined,
                  const ModelFloorSettings& s) {
  const Eigen::Index n = model_null.size();
  const double m = static_cast<double>(refined.size());
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(n);
  for (const auto* r : refined) mean += *r / m;
  std::vector<Eigen::VectorXd> columns;
  Modes modes;
  auto add = [&](Eigen::VectorXd column, std::string name) {
    if (column.cwiseQuotient(o.sigma).norm() <= 1e-12) return;  // no such mode in these rows
    columns.push_back(std::move(column));
    modes.names.push_back(std::move(name));
  };
  if (refined.size() >= 2)
    for (std::size_t j = 0; j < refined.size(); ++j)
      add((*refined[j] - mean) * std::sqrt((1.0 + 1.0 / m) / (m - 1.0)), fmt::format("mesh_draw_{}", j + 1));
  if (refined.size() >= 2)
    for (const auto& channel : s.scale_channels) {
      Eigen::VectorXd on = Eigen::VectorXd::Zero(n);
      for (Eigen::Index i = 0; i < n; ++i)
        if (floor_channel_of(o, i) == channel) on[i] = mean[i];
      const double norm2 = on.squaredNorm();
      if (norm2 <= 0.0) continue;
      // Each mesh's deviation, least-squares as a scale of the mean on the channel's rows.
      double scatter = 0.0;
      for (const auto* r : refined) scatter += std::pow(on.dot(*r - mean) / norm2, 2) / (m - 1.0);
      add(on * std::sqrt(scatter * (1.0 + 1.0 / m)), channel + "_scale");
    }
  if (s.unknown_fraction > 0.0) add(s.unknown_fraction * (mean - model_null), "difference");
  modes.columns.resize(n, static_cast<Eigen::Index>(columns.size()));
  for (std::size_t k = 0; k < columns.size(); ++k) modes.columns.col(static_cast<Eigen::Index>(k)) = columns[k];
  return modes;
}

// a* = gain e minimises |(e - U a) / sqrt(variance)|^2 + |a|^2.
Eigen::MatrixXd mode_gain(const Eigen::MatrixXd& modes, const Eigen::VectorXd& variance) {
  const Eigen::VectorXd w = variance.cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd whitened = w.asDiagonal() * modes;
  Eigen::MatrixXd normal = whitened.transpose() * whitened;
  normal.diagonal().array() += 1.0;
  return normal.ldlt().solve(whitened.transpose() * w.asDiagonal());
}

// The remainder's variance over the noise variance, per channel, that a miss `e` needs once the
// modes have taken their part: the fixed point of rho_c^2 = mean over the channel's rows of
// ((e - U a*) / noise)^2, a* fitted with the variance noise^2 (1 + rho^2) the diagnosis will use
// (starting from 0 the sequence rises monotonically to it).
std::map<std::string, double> remainder_for(const Observations& o, const Eigen::MatrixXd& modes, const Eigen::VectorXd& e,
                                            Eigen::VectorXd* left, Eigen::VectorXd* amplitudes) {
  const Eigen::Index n = e.size();
  std::map<std::string, double> rho2;
  std::map<std::string, int> rows;
  for (Eigen::Index i = 0; i < n; ++i) rho2[floor_channel_of(o, i)] = 0.0, ++rows[floor_channel_of(o, i)];
  Eigen::VectorXd residual = e, a = Eigen::VectorXd::Zero(modes.cols());
  for (int iteration = 0; iteration < 200; ++iteration) {
    Eigen::VectorXd variance(n);
    for (Eigen::Index i = 0; i < n; ++i) variance[i] = o.sigma[i] * o.sigma[i] * (1.0 + rho2[floor_channel_of(o, i)]);
    a = modes.cols() ? Eigen::VectorXd(mode_gain(modes, variance) * e) : a;
    residual = e - modes * a;
    std::map<std::string, double> next;
    for (Eigen::Index i = 0; i < n; ++i) next[floor_channel_of(o, i)] += std::pow(residual[i] / o.sigma[i], 2);
    double change = 0.0;
    for (auto& [channel, v] : next) {
      v /= rows[channel];
      change = std::max(change, std::abs(v - rho2[channel]) / std::max(v, 1e-12));
    }
    rho2 = next;
    if (change < 1e-9) break;
  }
  if (left) *left = residual;
  if (amplitudes) *amplitudes = a;
  return rho2;
}

std::map<std::string, double> channel_rms_over_noise(const Observations& o, const Eigen::VectorXd& v) {
  std::map<std::string, std::pair<double, int>> sums;
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    auto& s = sums[floor_channel_of(o, i)];
    s.first += std::pow(v[i] / o.sigma[i], 2);
    ++s.second;
  }
  std::map<std::string, double> rms;
  for (const auto& [channel, s] : sums) rms[channel] = std::sqrt(s.first / s.second);
  return rms;
}


// noise^2 + remainder^2 per row: the diagonal of the modal floor's covariance.
Eigen::VectorXd floor_variance(const Observations& o, const ModelFloor& f) {
  return (o.sigma.array().square() + f.sigma.array().square()).matrix();
}

// x^T C^-1 y for C = diag(variance) + U U^T (Woodbury).
class Metric {
 public:
  Metric(const Eigen::MatrixXd& modes, const Eigen::VectorXd& variance)
      : inverse_variance_(variance.cwiseInverse()), modes_(modes) {
    Eigen::MatrixXd inner = modes_.transpose() * inverse_variance_.asDiagonal() * modes_;
    inner.diagonal().array() += 1.0;
    inner_.compute(inner);
  }
  double dot(const Eigen::VectorXd& x, const Eigen::VectorXd& y) const {
    const Eigen::VectorXd wy = inverse_variance_.cwiseProduct(y);
    if (modes_.cols() == 0) return x.dot(wy);
    const Eigen::VectorXd ux = modes_.transpose() * inverse_variance_.cwiseProduct(x);
    return x.dot(wy) - ux.dot(inner_.solve(Eigen::VectorXd(modes_.transpose() * wy)));
  }

 private:
  Eigen::VectorXd inverse_variance_;
  Eigen::MatrixXd modes_;
  Eigen::LDLT<Eigen::MatrixXd> inner_;
};

Eigen::MatrixXd joined(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  Eigen::MatrixXd c(a.rows(), a.cols() + b.cols());
  c << a, b;
  return c;
}

// The gain of the floor's modes, their leverage and their record, from f.modes and the rows'
// noise^2 + remainder^2.
void finish_modal_floor(ModelFloor& f, const Observations& o, const Eigen::VectorXd& variance) {
  const Eigen::Index n = o.values.size();
  f.mode_gain = mode_gain(f.modes, variance);
  f.observed = o.values;
  // The held-out leak: a* sees every row, so a held-out group's rows are partly fitted by the
  // modes. Its size is the modes' leverage on the group (the hat matrix's diagonal summed over
  // the group's rows; over all rows it is at most the number of modes).
  const Eigen::VectorXd w = variance.cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd whitened = w.asDiagonal() * f.modes;
  Eigen::MatrixXd normal = whitened.transpose() * whitened;
  normal.diagonal().array() += 1.0;
  const Eigen::MatrixXd inverse = normal.ldlt().solve(Eigen::MatrixXd::Identity(normal.rows(), normal.cols()));
  const Eigen::VectorXd leverage = (whitened * inverse).cwiseProduct(whitened).rowwise().sum();
  // The chi-square over the data and the modes' rows is r^T C^-1 r ~ chi2(data rows): a data
  // row's expected square is 1 - h_i, a mode's E[a_j^2] = (M (I + M)^-1)_jj = 1 - inverse_jj.
  f.fitted_share.resize(n + f.modes.cols());
  f.fitted_share << leverage, inverse.diagonal();
  std::map<std::pair<std::string, int>, double> group_leverage;
  for (Eigen::Index i = 0; i < n; ++i)
    group_leverage[{floor_channel_of(o, i), o.group.empty() ? 0 : o.group[static_cast<std::size_t>(i)]}] += leverage[i];
  double largest = 0.0;
  for (const auto& [group, h] : group_leverage) largest = std::max(largest, h);
  nlohmann::json mode_record = nlohmann::json::array();
  for (Eigen::Index k = 0; k < f.modes.cols(); ++k) {
    nlohmann::json per_channel = nlohmann::json::object();
    for (const auto& [channel, rms] : channel_rms_over_noise(o, f.modes.col(k))) per_channel[channel] = rms;
    mode_record.push_back({{"mode", f.mode_names[static_cast<std::size_t>(k)]}, {"prior_sd_rms_over_noise", per_channel}});
  }
  // The modes' total size per channel: what a per-row variance would have had to carry.
  const Eigen::VectorXd modes_sd = f.modes.rowwise().norm();
  const auto modes_rms = channel_rms_over_noise(o, modes_sd);
  for (auto& [channel, c] : f.record.at("channels").items()) c["modes_sd_rms_over_noise"] = modes_rms.at(channel);
  f.record.update({{"modes", mode_record}, {"modes_leverage", {{"total", leverage.sum()}, {"largest_group", largest}}}});
}

}  // namespace

void make_modal_floor(ModelFloor& f, const Observations& o, const std::vector<Eigen::VectorXd>& refined,
                      const ModelFloorSettings& s) {
  PROSTASIM_CHECK(refined.size() >= 3, pipeline::UsageError,
                  "--model-floor-form modal needs --model-floor-meshes >= 3 (the remainder is calibrated by leaving "
                  "each refined mesh out)");
  const Eigen::Index n = o.values.size();
  std::vector<const Eigen::VectorXd*> all;
  for (const auto& r : refined) all.push_back(&r);
  // Leave-one-out: each refined mesh predicted by the others' mean and modes.
  std::map<std::string, double> rho2;
  nlohmann::json loo = nlohmann::json::array();
  for (std::size_t j = 0; j < refined.size(); ++j) {
    std::vector<const Eigen::VectorXd*> others;
    Eigen::VectorXd others_mean = Eigen::VectorXd::Zero(n);
    for (std::size_t k = 0; k < refined.size(); ++k)
      if (k != j) others.push_back(&refined[k]), others_mean += refined[k] / static_cast<double>(refined.size() - 1);
    const Modes modes = floor_modes(o, f.model_null, others, s);
    const Eigen::VectorXd miss = refined[j] - others_mean;
    Eigen::VectorXd left, a;
    const auto r2 = remainder_for(o, modes.columns, miss, &left, &a);
    nlohmann::json channels = nlohmann::json::object();
    const auto before = channel_rms_over_noise(o, miss);
    const auto after = channel_rms_over_noise(o, left);
    for (const auto& [channel, v] : r2) {
      const double previous = rho2.count(channel) ? rho2[channel] : 0.0;
      rho2[channel] = s.remainder == "mean" ? previous + v / static_cast<double>(refined.size()) : std::max(previous, v);
      channels[channel] = {{"miss_rms_over_noise", before.at(channel)}, {"after_modes_rms_over_noise", after.at(channel)}};
    }
    loo.push_back({{"left_out_mesh", j + 1},
                   {"channels", channels},
                   {"largest_mode_amplitude_prior_sd", a.size() ? a.cwiseAbs().maxCoeff() : 0.0}});
  }
  const Modes modes = floor_modes(o, f.model_null, all, s);
  f.modes = modes.columns;
  f.mode_names = modes.names;
  f.sigma.resize(n);
  Eigen::VectorXd variance(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double r2 = rho2[floor_channel_of(o, i)];
    f.sigma[i] = o.sigma[i] * std::sqrt(r2);
    variance[i] = o.sigma[i] * o.sigma[i] * (1.0 + r2);
  }
  for (auto& [channel, c] : f.record.at("channels").items()) {
    c["remainder_sigma_over_noise"] = std::sqrt(rho2[channel]);
    c["floor_sigma_rms_over_noise"] = std::sqrt(rho2[channel]);
    c.erase("leave_one_out_variance_scale");
  }
  f.record.update({{"form", "modal"}, {"remainder", s.remainder}, {"leave_one_out", loo}});
  finish_modal_floor(f, o, variance);
}

void calibrate_floor_along(ModelFloor& f, const Observations& o, const std::vector<FloorDirection>& directions,
                           const std::string& size) {
  PROSTASIM_CHECK(f.modal() && f.refined_nulls.size() >= 3, pipeline::UsageError,
                  "--model-floor-along-candidates needs the modal floor of three or more refined meshes");
  PROSTASIM_CHECK(size == "mean" || size == "largest", pipeline::UsageError,
                  fmt::format("--model-floor-along-size \"{}\": give mean or largest", size));
  const Eigen::Index n = o.values.size();
  const Eigen::VectorXd variance = floor_variance(o, f);
  const std::size_t m = f.refined_nulls.size();
  // The others' modes and miss for each left-out mesh, made once.
  std::vector<Eigen::MatrixXd> others_modes;
  std::vector<Eigen::VectorXd> misses;
  for (std::size_t j = 0; j < m; ++j) {
    std::vector<const Eigen::VectorXd*> others;
    Eigen::VectorXd others_mean = Eigen::VectorXd::Zero(n);
    for (std::size_t k = 0; k < m; ++k)
      if (k != j) others.push_back(&f.refined_nulls[k]), others_mean += f.refined_nulls[k] / static_cast<double>(m - 1);
    others_modes.push_back(floor_modes(o, f.model_null, others, f.settings).columns);
    misses.push_back(f.refined_nulls[j] - others_mean);
  }
  std::vector<const FloorDirection*> used;
  for (const auto& d : directions)
    if (d.rows.size() == n && d.rows.cwiseQuotient(o.sigma).norm() > 1e-12) used.push_back(&d);
  std::vector<double> alpha2(used.size(), 0.0);
  auto along_columns = [&]() {
    Eigen::MatrixXd c(n, static_cast<Eigen::Index>(used.size()));
    for (std::size_t k = 0; k < used.size(); ++k) c.col(static_cast<Eigen::Index>(k)) = std::sqrt(alpha2[k]) * used[k]->rows;
    return c;
  };
  nlohmann::json record = nlohmann::json::array();
  for (int pass = 1; pass <= 2; ++pass) {
    const Eigen::MatrixXd along = along_columns();
    const Metric full(joined(f.modes, along), variance);
    std::vector<double> next = alpha2;
    for (std::size_t k = 0; k < used.size(); ++k) {
      const Eigen::VectorXd& d = used[k]->rows;
      double sum = 0.0, largest = 0.0;
      for (std::size_t j = 0; j < m; ++j) {
        const Metric left(joined(others_modes[j], along), variance);
        const double t = std::pow(left.dot(d, misses[j]), 2) / left.dot(d, d);
        sum += t;
        largest = std::max(largest, t);
      }
      const double mean = sum / static_cast<double>(m);
      const double sized = size == "largest" ? largest : mean;
      if (sized > 1.0) next[k] += (sized - 1.0) / full.dot(d, d);
      record.push_back({{"pass", pass}, {"direction", used[k]->name}, {"left_out_score_mean", mean},
                        {"left_out_score_largest", largest}});
    }
    alpha2 = next;
  }
  const Eigen::MatrixXd along = along_columns();
  std::vector<std::string> names = f.mode_names;
  Eigen::MatrixXd modes = f.modes;
  for (std::size_t k = 0; k < used.size(); ++k) {
    if (alpha2[k] <= 0.0) continue;
    modes.conservativeResize(n, modes.cols() + 1);
    modes.col(modes.cols() - 1) = along.col(static_cast<Eigen::Index>(k));
    names.push_back("along_" + used[k]->name);
  }
  f.modes = modes;
  f.mode_names = names;
  f.record["along_candidates"] = {{"how", size == "largest"
                                              ? "a mode along each candidate's corrected sensitivity where a refined mesh, left "
                                                "out one at a time, scores above 1 along it, sized to the largest (two passes)"
                                              : "a mode along each candidate's corrected sensitivity where the refined meshes, left "
                                                "out one at a time, score above 1 on average along it (two passes)"},
                                  {"size", size},
                                  {"scores", record}};
  finish_modal_floor(f, o, variance);
}

}  // namespace prostasim::diagnosis
