#include "prostasim/diagnosis/diagnosis.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <map>
#include <set>

#include <Eigen/Dense>
#include <boost/math/distributions/chi_squared.hpp>
#include <boost/math/distributions/non_central_chi_squared.hpp>
#include <fmt/format.h>

#include "parallel_runs.hpp"
#include "prostasim/diagnosis/screening_level.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::diagnosis {
namespace {

// A flat view of the parameters of a set of active effects.
struct ParameterLayout {
  std::vector<const EffectSpec*> effects;
  std::vector<std::pair<const EffectSpec*, std::size_t>> entries;  // (effect, parameter index)

  void add(const EffectSpec* effect) {
    effects.push_back(effect);
    for (std::size_t i = 0; i < effect->parameters.size(); ++i) entries.emplace_back(effect, i);
  }
  std::size_t size() const { return entries.size(); }
  const EffectParameter& parameter(std::size_t k) const {
    return entries[k].first->parameters[entries[k].second];
  }
  Eigen::VectorXd flatten(const EffectValues& values) const {
    Eigen::VectorXd theta(size());
    for (std::size_t k = 0; k < size(); ++k) {
      const auto& [effect, index] = entries[k];
      const auto found = values.find(effect->name);
      theta[k] = found != values.end() ? found->second.at(index) : effect->parameters[index].null_value;
    }
    return theta;
  }
  EffectValues unflatten(const Eigen::VectorXd& theta, EffectValues base) const {
    for (const EffectSpec* effect : effects) base[effect->name].assign(effect->parameters.size(), 0.0);
    for (std::size_t k = 0; k < size(); ++k) {
      const auto& [effect, index] = entries[k];
      base[effect->name][index] = theta[k];
    }
    return base;
  }
  Eigen::VectorXd clamp(Eigen::VectorXd theta) const {
    for (std::size_t k = 0; k < size(); ++k)
      theta[k] = std::clamp(theta[k], parameter(k).lower, parameter(k).upper);
    return theta;
  }
};

class Problem {
 public:
  Problem(const ForwardModel& model, const Observations& observations, int threads)
      : model_(model), observations_(observations), threads_(std::max(1, threads)), slots_(threads_) {}

  // Weighted residual (measured - predicted) / sigma. Safe to call from several threads (at most
  // `threads` forward runs proceed at once).
  Eigen::VectorXd residual(const EffectValues& values) {
    ++evaluations;
    Eigen::VectorXd predicted;
    {
      const RunSlot slot(slots_);
      predicted = model_(values);
    }
    PROSTASIM_CHECK(predicted.size() == observations_.values.size(), pipeline::InternalError,
                    fmt::format("forward model returned {} values for {} observations",
                                predicted.size(), observations_.values.size()));
    PROSTASIM_CHECK(predicted.allFinite(), pipeline::InternalError, "forward model returned NaN or Inf");
    return (observations_.values - predicted).cwiseQuotient(observations_.sigma);
  }

  // d(weighted prediction)/d(theta) by forward differences, stepping inward at a bound.
  Eigen::MatrixXd jacobian(const ParameterLayout& layout, const Eigen::VectorXd& theta,
                           const EffectValues& base, const Eigen::VectorXd& residual_at_theta) {
    Eigen::MatrixXd jacobian(residual_at_theta.size(), static_cast<Eigen::Index>(layout.size()));
    run_all(layout.size(), threads_, [&](std::size_t k) {
      const EffectParameter& parameter = layout.parameter(k);
      double h = parameter.step;
      if (theta[k] + h > parameter.upper) h = -h;
      Eigen::VectorXd shifted = theta;
      shifted[k] += h;
      const Eigen::VectorXd r = residual(layout.unflatten(shifted, base));
      // residual = (y - f)/sigma, so d(f/sigma) = -(dr).
      jacobian.col(static_cast<Eigen::Index>(k)) = -(r - residual_at_theta) / h;
    });
    return jacobian;
  }

  const Observations& observations() const { return observations_; }
  int threads() const { return threads_; }
  std::atomic<int> evaluations{0};

 private:
  const ForwardModel& model_;
  const Observations& observations_;
  int threads_;
  RunSlots slots_;
};

Eigen::MatrixXd project_out(const Eigen::MatrixXd& columns, const Eigen::MatrixXd& fitted) {
  if (fitted.cols() == 0) return columns;
  return columns - fitted * (pseudo_inverse_normal(fitted) * (fitted.transpose() * columns));
}

// Rows of each held-out split: (fit rows, predict rows).
std::vector<std::pair<std::vector<Eigen::Index>, std::vector<Eigen::Index>>> held_out_splits(
    const Observations& observations, const DiagnosisOptions& options) {
  std::vector<int> groups(observations.group.begin(), observations.group.end());
  std::sort(groups.begin(), groups.end());
  groups.erase(std::unique(groups.begin(), groups.end()), groups.end());
  std::vector<std::pair<std::vector<Eigen::Index>, std::vector<Eigen::Index>>> splits;
  const bool fit_priors = options.held_out_rows == HeldOutRows::measurements && !observations.prior.empty();
  auto split_by = [&](const std::function<bool(int)>& predicted_group) {
    std::pair<std::vector<Eigen::Index>, std::vector<Eigen::Index>> split;
    for (Eigen::Index row = 0; row < observations.values.size(); ++row) {
      const auto i = static_cast<std::size_t>(row);
      const bool predicted = predicted_group(observations.group[i]) && !(fit_priors && observations.prior[i]);
      (predicted ? split.second : split.first).push_back(row);
    }
    if (!split.first.empty() && !split.second.empty()) splits.push_back(std::move(split));
  };
  if (options.held_out == HeldOutScheme::leave_one_group_out) {
    for (int g : groups) split_by([g](int group) { return group == g; });
  } else {
    const std::size_t fitted = std::max<std::size_t>(
        1, static_cast<std::size_t>(std::floor(options.prefix_fraction * groups.size())));
    const int first_predicted = groups[std::min(fitted, groups.size() - 1)];
    split_by([first_predicted](int group) { return group >= first_predicted; });
  }
  return splits;
}

// The channel of a row ("all" when the observations name none).
const std::string& channel_of(const Observations& observations, Eigen::Index row) {
  static const std::string all = "all";
  return observations.channel.empty() ? all : observations.channel[static_cast<std::size_t>(row)];
}

// Held-out prediction error (RMS in units of sigma), in total and per channel, linearised about
// the full-data fit: refitting without the held-out rows moves theta by (J_R^T J_R)^+ J_R^T r_R
// to first order. Every row is predicted by a fit that did not see it (its marker, force block
// or the later part of the insertion left out).
struct HeldOut {
  double rms = 0.0;
  std::map<std::string, double> channel_rms;
};

HeldOut held_out_error(const Eigen::VectorXd& residual, const Eigen::MatrixXd& jacobian,
                       const Observations& observations, const DiagnosisOptions& options) {
  double sum = 0.0;
  std::size_t count = 0;
  std::map<std::string, std::pair<double, std::size_t>> channels;
  for (const auto& [fit_rows, predict_rows] : held_out_splits(observations, options)) {
    Eigen::VectorXd correction = Eigen::VectorXd::Zero(jacobian.cols());
    if (jacobian.cols() > 0) {
      Eigen::MatrixXd j_fit(static_cast<Eigen::Index>(fit_rows.size()), jacobian.cols());
      Eigen::VectorXd r_fit(static_cast<Eigen::Index>(fit_rows.size()));
      for (std::size_t i = 0; i < fit_rows.size(); ++i) {
        j_fit.row(static_cast<Eigen::Index>(i)) = jacobian.row(fit_rows[i]);
        r_fit[static_cast<Eigen::Index>(i)] = residual[fit_rows[i]];
      }
      // residual = y - f; removing rows shifts theta so that f moves by J * correction.
      correction = pseudo_inverse_normal(j_fit) * (j_fit.transpose() * r_fit);
    }
    for (Eigen::Index row : predict_rows) {
      const double predicted = residual[row] - jacobian.row(row).dot(correction);
      sum += predicted * predicted;
      ++count;
      auto& [channel_sum, channel_count] = channels[channel_of(observations, row)];
      channel_sum += predicted * predicted;
      ++channel_count;
    }
  }
  HeldOut out;
  out.rms = count ? std::sqrt(sum / static_cast<double>(count)) : 0.0;
  for (const auto& [name, entry] : channels)
    out.channel_rms[name] = std::sqrt(entry.first / static_cast<double>(entry.second));
  return out;
}

// In-sample RMS of the weighted residual per channel.
std::map<std::string, double> channel_rms(const Eigen::VectorXd& residual, const Observations& observations) {
  std::map<std::string, std::pair<double, std::size_t>> channels;
  for (Eigen::Index row = 0; row < residual.size(); ++row) {
    auto& [sum, count] = channels[channel_of(observations, row)];
    sum += residual[row] * residual[row];
    ++count;
  }
  std::map<std::string, double> out;
  for (const auto& [name, entry] : channels) out[name] = std::sqrt(entry.first / static_cast<double>(entry.second));
  return out;
}

// Sum over each channel's rows of the squared change between two weighted residuals.
std::map<std::string, double> channel_noncentrality(const Eigen::VectorXd& a, const Eigen::VectorXd& b,
                                                    const Observations& observations) {
  std::map<std::string, double> out;
  for (Eigen::Index row = 0; row < a.size(); ++row) {
    const double d = a[row] - b[row];
    out[channel_of(observations, row)] += d * d;
  }
  return out;
}

struct FitState {
  Eigen::VectorXd theta;
  Eigen::VectorXd residual;
  Eigen::MatrixXd jacobian;  // of the weighted prediction
  int iterations = 0;
  int evaluations = 0;  // forward evaluations of this fit (cached elastic runs included)
  bool converged = false;
};

// The damped Gauss-Newton step (scaled parameters) with the parameters that sit on a bound and
// whose gradient points out of the range held there (the active set; KKT: their multiplier has
// the right sign). Clamping the coupled step after the fact instead moves the free parameters by
// a step computed for a move the bound forbids, and a fit pinned at an edge creeps: the demo's
// two-effect case spent 25 Levenberg-Marquardt iterations and a restart (about half of all its
// elastic runs) on a pair whose second factor ended at its upper bound. With no parameter held
// the reduced system is the whole one (same values, same solve), so interior fits are unchanged.
Eigen::VectorXd damped_step(const Eigen::MatrixXd& normal, const Eigen::VectorXd& gradient, double lambda,
                            const Eigen::VectorXd& theta, const ParameterLayout& layout) {
  std::vector<Eigen::Index> free;
  for (std::size_t k = 0; k < layout.size(); ++k) {
    const auto i = static_cast<Eigen::Index>(k);
    const EffectParameter& p = layout.parameter(k);
    const bool held = (theta[i] >= p.upper && gradient[i] > 0.0) || (theta[i] <= p.lower && gradient[i] < 0.0);
    if (!held) free.push_back(i);
  }
  const auto size = static_cast<Eigen::Index>(free.size());
  Eigen::VectorXd step = Eigen::VectorXd::Zero(gradient.size());
  if (size == 0) return step;
  Eigen::MatrixXd damped(size, size);
  Eigen::VectorXd reduced(size);
  for (Eigen::Index a = 0; a < size; ++a) {
    reduced[a] = gradient[free[static_cast<std::size_t>(a)]];
    for (Eigen::Index b = 0; b < size; ++b)
      damped(a, b) = normal(free[static_cast<std::size_t>(a)], free[static_cast<std::size_t>(b)]);
  }
  damped.diagonal() += lambda * (damped.diagonal().array() + 1e-12).matrix();
  const Eigen::VectorXd solved = damped.ldlt().solve(reduced);
  for (Eigen::Index a = 0; a < size; ++a) step[free[static_cast<std::size_t>(a)]] = solved[a];
  return step;
}

// Bounded Levenberg-Marquardt in parameters scaled by their natural steps. initial_jacobian (if
// given) is the Jacobian at the start point, e.g. from the screening.
FitState fit_parameters(Problem& problem, const ParameterLayout& layout, Eigen::VectorXd theta,
                        const EffectValues& base, const DiagnosisOptions& options,
                        const Eigen::MatrixXd* initial_jacobian) {
  FitState state;
  auto evaluate = [&](const Eigen::VectorXd& at) {
    ++state.evaluations;
    return problem.residual(layout.unflatten(at, base));
  };
  auto differentiate = [&]() {
    state.evaluations += static_cast<int>(layout.size());
    return problem.jacobian(layout, state.theta, base, state.residual);
  };
  state.theta = layout.clamp(std::move(theta));
  state.residual = evaluate(state.theta);
  double cost = state.residual.squaredNorm();
  Eigen::VectorXd scale(static_cast<Eigen::Index>(layout.size()));
  for (std::size_t k = 0; k < layout.size(); ++k) scale[static_cast<Eigen::Index>(k)] = layout.parameter(k).step;
  const bool given = initial_jacobian && initial_jacobian->rows() == state.residual.size() &&
                     initial_jacobian->cols() == static_cast<Eigen::Index>(layout.size());
  state.jacobian = given ? *initial_jacobian : differentiate();
  bool fresh = true;        // a finite-difference Jacobian at the current point
  bool confirming = false;  // converged once on a secant Jacobian; now checked with a fresh one
  double lambda = 1e-3;
  for (state.iterations = 0; state.iterations < options.max_iterations; ++state.iterations) {
    const Eigen::MatrixXd j_scaled = state.jacobian * scale.asDiagonal();
    const Eigen::MatrixXd normal = j_scaled.transpose() * j_scaled;
    const Eigen::VectorXd gradient = j_scaled.transpose() * state.residual;
    bool improved = false;
    for (int attempt = 0; attempt < 8 && !improved; ++attempt) {
      const Eigen::VectorXd step = damped_step(normal, gradient, lambda, state.theta, layout);
      const Eigen::VectorXd candidate = layout.clamp(state.theta + scale.cwiseProduct(step));
      const Eigen::VectorXd scaled_move = (candidate - state.theta).cwiseQuotient(scale);
      if (scaled_move.norm() < 1e-9) break;  // pinned at a bound
      // What the linearised model promises for this move: below the convergence threshold a
      // forward run can only confirm convergence, or fail by round-off and set off a cascade of
      // ever more damped runs of the same point (seen: six such runs at the end of every fit).
      const double promised = cost - (state.residual - j_scaled * scaled_move).squaredNorm();
      if (promised < 1e-7 * cost) break;
      const Eigen::VectorXd r = evaluate(candidate);
      const double candidate_cost = r.squaredNorm();
      if (candidate_cost < cost) {
        const double relative_drop = (cost - candidate_cost) / std::max(cost, 1e-300);
        const Eigen::VectorXd moved_by = candidate - state.theta;
        const double moved = moved_by.cwiseQuotient(scale).norm();
        if (options.broyden) {
          // Rank-one secant update: J dtheta must reproduce the change of the weighted prediction.
          const Eigen::VectorXd change = -(r - state.residual);
          const double norm2 = moved_by.squaredNorm();
          if (norm2 > 0) state.jacobian += (change - state.jacobian * moved_by) * moved_by.transpose() / norm2;
        }
        state.theta = candidate;
        state.residual = r;
        cost = candidate_cost;
        lambda = std::max(lambda / 10.0, 1e-9);
        improved = true;
        fresh = false;
        if (relative_drop < 1e-7 || moved < 1e-4) state.converged = true;
      } else if (!fresh) {
        break;  // a secant Jacobian that mispredicts is refreshed (below), not damped run after run
      } else {
        // Damping that matters at once: after a run of successes lambda is ~1e-9, and ten times
        // that moves the same point again (five wasted runs per failure before).
        lambda = std::max(lambda * 10.0, 1e-3);
      }
    }
    if (!improved) {
      if (!fresh) {
        // A secant (or stale) Jacobian may point the wrong way: retry with finite differences.
        state.jacobian = differentiate();
        fresh = true;
        lambda = 1e-3;
        continue;
      }
      state.converged = true;  // no descent left within the bounds
    }
    if (state.converged && !fresh && !confirming) {
      // Converged on a secant Jacobian: confirm with finite differences (a direction the secant
      // updates never explored, e.g. a parameter without sensitivity at the start, may remain).
      state.jacobian = differentiate();
      fresh = true;
      state.converged = false;
      confirming = true;
      lambda = 1e-3;
      continue;
    }
    if (state.converged) break;
    if (!options.broyden) {
      state.jacobian = differentiate();
      fresh = true;
    }
  }
  if (!fresh) state.jacobian = differentiate();
  return state;
}

double log_n(std::size_t n) { return std::log(static_cast<double>(n)); }

// A candidate's start for a restart: its typical value, or the middle of its range.
Eigen::VectorXd restart_point(const ParameterLayout& layout, Eigen::VectorXd theta, std::size_t first) {
  for (std::size_t k = first; k < layout.size(); ++k) {
    const EffectParameter& p = layout.parameter(k);
    theta[static_cast<Eigen::Index>(k)] = std::isfinite(p.typical) ? p.typical : 0.5 * (p.lower + p.upper);
  }
  return layout.clamp(std::move(theta));
}

std::string join(const std::vector<std::string>& names, const char* separator = ", ") {
  std::string text;
  for (const auto& name : names) text += (text.empty() ? "" : separator) + name;
  return text;
}

}  // namespace

double degrees_of_freedom(const Observations& observations, int fitted) {
  const double shares = observations.fitted_share.size() ? observations.fitted_share.sum() : 0.0;
  return std::max(1.0, static_cast<double>(observations.values.size()) - shares - fitted);
}

double residual_p_value(const Eigen::VectorXd& residual, const Observations& observations, int fitted, bool per_channel) {
  PROSTASIM_CHECK(residual.size() == observations.values.size(), pipeline::InternalError,
                  "a residual and its observations differ in length");
  double p = chi_square_upper_tail(residual.squaredNorm(), degrees_of_freedom(observations, fitted));
  if (!per_channel) return p;
  std::map<std::string, std::pair<double, double>> channels;  // chi-square, degrees of freedom
  for (Eigen::Index row = 0; row < residual.size(); ++row) {
    auto& [sum, dof] = channels[channel_of(observations, row)];
    sum += residual[row] * residual[row];
    dof += 1.0 - (observations.fitted_share.size() ? observations.fitted_share[row] : 0.0);
  }
  if (channels.size() < 2) return p;
  for (const auto& [name, entry] : channels) {
    // The fitted parameters are charged to every channel (conservative).
    const double q = chi_square_upper_tail(entry.first, std::max(1.0, entry.second - fitted));
    p = std::min(p, std::min(1.0, q * static_cast<double>(channels.size())));
  }
  return p;
}


double chi_square_upper_quantile(double alpha, int dof) {
  return boost::math::quantile(boost::math::complement(boost::math::chi_squared(dof), alpha));
}

double detection_probability(double noncentrality, int dof, double alpha) {
  const double critical = chi_square_upper_quantile(alpha, dof);
  if (noncentrality <= 0.0) return alpha;
  return boost::math::cdf(
      boost::math::complement(boost::math::non_central_chi_squared(dof, noncentrality), critical));
}

double chi_square_upper_tail(double x, double dof) {
  if (dof <= 0) return x > 0 ? 0.0 : 1.0;
  if (x <= 0) return 1.0;
  return boost::math::cdf(boost::math::complement(boost::math::chi_squared(dof), x));
}

namespace {

// The detection limits against the model as given (DiagnosisOptions::detection_powers). For every
// candidate, each parameter's noncentrality per unit change is the smaller of the tangent at its null
// (the first screening's sensitivity, else one run per parameter) and, where the null is a bound of
// the range, the secant to its typical value (one run each): a saturating effect, such as boundary
// springs whose first stiffness does most, shows far less at its typical size than its tangent says. With `score_test` the secant
// counts only along the tangents, as the score test sees it. Where the secant decides and a power's
// limit lies past the typical value, the secant is measured again at the limit (saturation goes on
// past the typical value: the default phantom's springs show 0.62 of the typical secant's signature
// at 1 kPa/mm), until the limit moves by less than 1 % (at most 4 runs per power).
void detection_limits_as_given(Problem& problem, const std::vector<EffectSpec>& candidates,
                               const std::set<std::string>& skip, const Eigen::VectorXd& residual,
                               const std::map<std::string, Eigen::MatrixXd>& screened_raw,
                               const std::function<DetectionTest(const EffectSpec&)>& test, bool score_test,
                               const std::vector<double>& powers, DiagnosisResult& result) {
  const EffectValues values;  // every effect at its null
  std::vector<const EffectSpec*> open;
  for (const auto& c : candidates)
    if (!skip.count(c.name)) open.push_back(&c);
  std::vector<std::vector<DetectionLimit>> limits(open.size());
  std::vector<char> failed(open.size(), 0);  // not vector<bool>: written from several threads
  run_all(open.size(), problem.threads(), [&](std::size_t i) {
    const EffectSpec& spec = *open[i];
    try {
      Eigen::MatrixXd tangent;
      if (const auto found = screened_raw.find(spec.name); found != screened_raw.end()) tangent = found->second;
      else {
        ParameterLayout single;
        single.add(&spec);
        tangent = problem.jacobian(single, single.flatten({}), values, residual);
      }
      // The noncentrality of parameter k moved `distance` from its null (toward the inside of the range).
      const auto seen_at = [&](std::size_t k, double distance) {
        const EffectParameter& p = spec.parameters[k];
        EffectValues shifted = values;
        std::vector<double> own;
        for (const auto& q : spec.parameters) own.push_back(q.null_value);
        own[k] = p.null_value <= p.lower ? p.null_value + distance : p.null_value - distance;
        shifted[spec.name] = own;
        // residual = (y - f)/sigma: the weighted prediction moves by -(change of the residual).
        const Eigen::MatrixXd change = -(problem.residual(shifted) - residual);
        // A score test sees only the part of the signature along its own sensitivities (the
        // tangents): a saturated signature need not point where the steep start did.
        if (!score_test) return change.squaredNorm();
        const Eigen::VectorXd along = tangent.transpose() * change.col(0);
        return along.dot(pseudo_inverse_normal(tangent) * along);
      };
      const Eigen::VectorXd tangent_per_unit = tangent.colwise().squaredNorm().transpose();
      Eigen::VectorXd per_unit = tangent_per_unit;
      std::vector<double> secant_at(spec.parameters.size(), 0.0), secant_seen(spec.parameters.size(), 0.0);
      for (std::size_t k = 0; k < spec.parameters.size(); ++k) {
        const EffectParameter& p = spec.parameters[k];
        // Only where the null is a bound of the range (springs, relaxed fraction, sliding, the
        // law's blend): such an effect starts where its response is steepest or flattest. A
        // two-sided one (a stiffness factor) is smooth through its null, where the tangent is the
        // first-order answer (coarse case: prostate x 0.773 / x 1.23 by the tangent, x 0.751 /
        // x 1.25 with the secant), and its run is saved.
        const bool one_sided = p.null_value <= p.lower || p.null_value >= p.upper;
        if (!one_sided || !std::isfinite(p.typical) || p.typical == p.null_value) continue;
        secant_at[k] = std::abs(p.typical - p.null_value);
        secant_seen[k] = seen_at(k, secant_at[k]);
        const auto index = static_cast<Eigen::Index>(k);
        per_unit[index] = std::min(per_unit[index], secant_seen[k] / std::pow(secant_at[k], 2));
      }
      for (const double power : powers) {
        Eigen::VectorXd at_power = per_unit;
        for (std::size_t k = 0; k < spec.parameters.size(); ++k) {
          const auto index = static_cast<Eigen::Index>(k);
          if (secant_at[k] <= 0.0 || per_unit[index] >= tangent_per_unit[index]) continue;  // the tangent decides
          const EffectParameter& p = spec.parameters[k];
          const double needed = noncentrality_for_power(test(spec).dof, test(spec).alpha, power);
          const double range = p.null_value <= p.lower ? p.upper - p.null_value : p.null_value - p.lower;
          // Power law through the last two secants (the first step assumes a linear signature,
          // as the per-unit figure does), clamped to the range's end.
          double at = secant_at[k], seen = secant_seen[k], exponent = 2.0;
          double shift = at * std::pow(needed / seen, 1.0 / exponent);
          for (int run = 0; run < 4 && shift > 1.01 * at && at < range; ++run) {
            const double next_at = std::min(shift, range);
            const double next_seen = seen_at(k, next_at);
            if (next_seen > seen) exponent = std::clamp(std::log(next_seen / seen) / std::log(next_at / at), 0.05, 2.0);
            const double next_shift = next_at * std::pow(needed / std::max(next_seen, 1e-300), 1.0 / exponent);
            const bool settled = std::abs(next_shift - shift) <= 0.01 * shift;
            at = next_at, seen = next_seen, shift = next_shift;
            if (settled) break;
          }
          at_power[index] = std::min(per_unit[index], needed / (shift * shift));
        }
        const auto one = detection_limits(at_power, spec, test(spec), {power});
        limits[i].insert(limits[i].end(), one.begin(), one.end());
      }
    } catch (const std::exception&) {
      failed[i] = 1;  // a forward run failed: no limit for this candidate
    }
  });
  for (std::size_t i = 0; i < open.size(); ++i) {
    if (failed[i]) continue;
    // In the order detection_limits gives them: per parameter, then per power.
    std::vector<DetectionLimit> ordered;
    for (const auto& p : open[i]->parameters)
      for (const auto& d : limits[i])
        if (d.parameter == p.name) ordered.push_back(d);
    result.detection_limits[open[i]->name] = ordered;
  }
}

// The backward step (DiagnosisOptions::backward_step): each effect added before this round's
// `just_added` is refitted out, the others free from their values (the start Jacobian is the
// active one without its columns); the one whose removal the data need least is removed when they
// do not refuse it, and the rest are tested again. Updates the active set, the values, the
// residual and its Jacobian, and records every refit in the round.
void backward_steps(Problem& problem, const Observations& observations, const DiagnosisOptions& options,
                    double alpha_per_candidate, const std::vector<std::string>& just_added, ParameterLayout& active,
                    DiagnosisResult& result, Eigen::VectorXd& residual, Eigen::MatrixXd& active_jacobian,
                    DiagnosisRound& round, const std::function<void(const std::string&)>& say) {
  auto is_new = [&](const EffectSpec* spec) {
    return std::find(just_added.begin(), just_added.end(), spec->name) != just_added.end();
  };
  auto without = [&](const EffectSpec* removed) {
    ParameterLayout layout;
    for (const EffectSpec* spec : active.effects)
      if (spec != removed) layout.add(spec);
    return layout;
  };
  for (;;) {
    std::vector<const EffectSpec*> earlier;
    for (const EffectSpec* spec : active.effects)
      if (!is_new(spec)) earlier.push_back(spec);
    if (earlier.empty()) return;
    const double chi_square_with = residual.squaredNorm();
    std::vector<BackwardStep> steps(earlier.size());
    std::vector<FitState> states(earlier.size());
    std::vector<ParameterLayout> layouts;
    for (const EffectSpec* spec : earlier) layouts.push_back(without(spec));
    run_all(earlier.size(), problem.threads(), [&](std::size_t i) {
      const EffectSpec* removed = earlier[i];
      const ParameterLayout& layout = layouts[i];
      std::vector<Eigen::Index> kept_columns;
      for (std::size_t k = 0; k < active.size(); ++k)
        if (active.entries[k].first != removed) kept_columns.push_back(static_cast<Eigen::Index>(k));
      const Eigen::MatrixXd start_jacobian = active_jacobian(Eigen::all, kept_columns);
      EffectValues base = result.final_values;
      base.erase(removed->name);
      BackwardStep& step = steps[i];
      step.effect = removed->name;
      try {
        states[i] = fit_parameters(problem, layout, layout.flatten(base), base, options, &start_jacobian);
        step.converged = states[i].converged;
        step.values = layout.unflatten(states[i].theta, base);
      } catch (const std::exception& e) {
        step.decision = fmt::format("kept: the refit without it failed ({})", e.what());
      }
    });
    std::size_t best = steps.size();
    for (std::size_t i = 0; i < steps.size(); ++i) {
      BackwardStep& step = steps[i];
      if (!step.decision.empty()) continue;
      const ParameterLayout& layout = layouts[i];
      step.chi_square_without = states[i].residual.squaredNorm();
      step.chi_square_increase = step.chi_square_without - chi_square_with;
      step.increase_p_value = chi_square_upper_tail(std::max(0.0, step.chi_square_increase),
                                                    static_cast<int>(earlier[i]->parameters.size()));
      step.p_value_without =
          residual_p_value(states[i].residual, observations, static_cast<int>(layout.size()), options.per_channel_test);
      if (!step.converged) {
        step.decision = "kept: the refit without it did not converge";
        continue;
      }
      const bool not_refused = step.increase_p_value >= alpha_per_candidate;
      // Past the noise the effects were added on their own score tests, with the residual at the
      // noise already: there only the rise of the chi-square can say an earlier effect is not needed.
      const bool not_needed = !options.screen_past_noise && step.p_value_without > options.significance;
      if (!not_refused && !not_needed) {
        step.decision = fmt::format(
            "kept: without it the chi-square rises by {:.1f} (p = {:.2g} < {:.2g}) and the residual is above the "
            "noise (p = {:.3g})",
            step.chi_square_increase, step.increase_p_value, alpha_per_candidate, step.p_value_without);
        continue;
      }
      step.decision = not_refused
                          ? fmt::format("removable: without it the chi-square rises by only {:.1f} (p = {:.2g})",
                                        step.chi_square_increase, step.increase_p_value)
                          : fmt::format("removable: without it the residual is at the noise (chi-square {:.1f}, "
                                        "p = {:.3g} > {})",
                                        step.chi_square_without, step.p_value_without, options.significance);
      if (best == steps.size() || step.chi_square_increase < steps[best].chi_square_increase) best = i;
    }
    if (best < steps.size()) {
      steps[best].removed = true;
      steps[best].decision.replace(0, std::string("removable").size(), "removed");
      for (std::size_t i = 0; i < steps.size(); ++i)
        if (i != best && steps[i].decision.rfind("removable", 0) == 0)
          steps[i].decision = "kept this time (" + steps[i].decision + "; another needed less is removed first)";
    }
    for (const BackwardStep& step : steps) {
      say(fmt::format("  back   {:<40} {}", step.effect, step.decision));
      round.backward.push_back(step);
    }
    if (best == steps.size()) return;
    const std::string name = earlier[best]->name;
    active = layouts[best];
    result.final_values = steps[best].values;
    residual = states[best].residual;
    active_jacobian = states[best].jacobian;
    result.added_effects.erase(std::find(result.added_effects.begin(), result.added_effects.end(), name));
    result.removed_effects.push_back(name);
  }
}

}  // namespace

DiagnosisResult diagnose(const ForwardModel& model, const Observations& observations,
                         const std::vector<EffectSpec>& candidates,
                         const DiagnosisOptions& options) {
  const auto n = static_cast<std::size_t>(observations.values.size());
  PROSTASIM_CHECK(n > 0, pipeline::InputError, "no observations to diagnose");
  PROSTASIM_CHECK(static_cast<std::size_t>(observations.sigma.size()) == n &&
                      observations.group.size() == n &&
                      (observations.channel.empty() || observations.channel.size() == n) &&
                      (observations.fitted_share.size() == 0 || static_cast<std::size_t>(observations.fitted_share.size()) == n) &&
                      (observations.prior.empty() || observations.prior.size() == n),
                  pipeline::InputError, "observations, noise levels, groups, channels, shares and prior flags differ in length");
  PROSTASIM_CHECK((observations.sigma.array() > 0).all(), pipeline::InputError,
                  "measurement noise levels must be positive");
  std::size_t largest = 0;
  for (const auto& candidate : candidates) largest = std::max(largest, candidate.parameters.size());
  PROSTASIM_CHECK(n > largest + 1, pipeline::InputError,
                  fmt::format("{} observations are too few to fit an effect with {} parameters",
                              n, largest));
  auto say = [&](const std::string& line) {
    if (options.progress) options.progress(line);
  };

  Problem problem(model, observations, options.threads);
  DiagnosisResult result;
  ParameterLayout active;
  std::set<std::string> used, unavailable;
  Eigen::VectorXd residual = problem.residual({});
  result.channel_rms_before = channel_rms(residual, observations);
  Eigen::MatrixXd active_jacobian(static_cast<Eigen::Index>(n), 0);
  const double alpha_per_candidate =
      options.significance / static_cast<double>(std::max<std::size_t>(1, candidates.size()));
  bool stopped_at_noise = false;
  // The first round's per-candidate level past the noise (the detection limits use it).
  double first_screening_level = alpha_per_candidate / 2.0;
  // The first round's unprojected sensitivities at the model as given (the detection limits reuse
  // them; empty when it did not screen) and its residual.
  std::map<std::string, Eigen::MatrixXd> first_raw;
  const Eigen::VectorXd first_residual = residual;

  for (int round_index = 0; round_index < options.max_rounds; ++round_index) {
    DiagnosisRound round;
    round.chi_square = residual.squaredNorm();
    round.degrees_of_freedom = static_cast<int>(std::lround(degrees_of_freedom(observations, static_cast<int>(active.size()))));
    round.p_value = residual_p_value(residual, observations, static_cast<int>(active.size()), options.per_channel_test);
    say(fmt::format("round {}: chi-square {:.1f} on {} dof (p = {:.3g})", round_index + 1,
                    round.chi_square, round.degrees_of_freedom, round.p_value));
    // With screen_past_noise the residual test is held at half the level, the candidates' scores
    // at the other half (below, after the screening).
    const double residual_level = options.screen_past_noise ? options.significance / 2.0 : options.significance;
    const bool at_noise = round.p_value > residual_level;
    if (at_noise && !options.screen_past_noise) {
      round.decision = fmt::format(
          "residual is at the noise level (chi-square {:.1f} on {} dof, p = {:.3g} > {}): no "
          "further effect detected",
          round.chi_square, round.degrees_of_freedom, round.p_value, options.significance);
      result.rounds.push_back(round);
      stopped_at_noise = true;
      break;
    }

    // 1. Screen: how much of the residual can each candidate's sensitivity explain?
    const EffectValues current = active.unflatten(active.flatten(result.final_values), result.final_values);
    std::map<std::string, Eigen::MatrixXd> raw_sensitivity;  // unprojected, for the fits
    std::vector<Eigen::MatrixXd> screened_sensitivities;     // projected, for the screening's level
    std::vector<const EffectSpec*> screened_candidates;
    std::vector<const EffectSpec*> to_screen;
    for (const auto& candidate : candidates)
      if (!used.count(candidate.name) && !unavailable.count(candidate.name)) to_screen.push_back(&candidate);
    // The candidates' finite-difference columns are independent forward runs: all at once.
    std::vector<Eigen::MatrixXd> raws(to_screen.size());
    std::vector<std::string> failures(to_screen.size());
    run_all(to_screen.size(), problem.threads(), [&](std::size_t i) {
      ParameterLayout single;
      single.add(to_screen[i]);
      try {
        raws[i] = problem.jacobian(single, single.flatten({}), current, residual);
      } catch (const std::exception& e) {
        failures[i] = e.what();
      }
    });
    for (std::size_t i = 0; i < to_screen.size(); ++i) {
      const EffectSpec& candidate = *to_screen[i];
      ScreeningResult screening;
      screening.effect = candidate.name;
      if (!failures[i].empty()) {
        // A candidate the forward model cannot evaluate (a solver failure) is reported and left
        // out; it never stops the diagnosis of the others.
        screening.unavailable = failures[i];
        unavailable.insert(candidate.name);
        say(fmt::format("  screen {:<40} unavailable: {}", candidate.name, failures[i]));
        round.screening.push_back(screening);
        continue;
      }
      const Eigen::MatrixXd& raw = raws[i];
      raw_sensitivity[candidate.name] = raw;
      const Eigen::MatrixXd sensitivity = project_out(raw, active_jacobian);
      screened_sensitivities.push_back(sensitivity);
      screened_candidates.push_back(&candidate);
      const Eigen::VectorXd projected = sensitivity.transpose() * residual;
      const double score = projected.dot(pseudo_inverse_normal(sensitivity) * projected);
      screening.score_statistic = score;
      screening.p_value = chi_square_upper_tail(score, static_cast<int>(candidate.parameters.size()));
      screening.explained_fraction = score / std::max(round.chi_square, 1e-300);
      std::vector<std::string> held;
      screening.feasible_score = feasible_score(sensitivity, residual, candidate, held);
      if (screening.feasible_score <= 1e-9 * std::max(score, 1e-300))
        screening.infeasible = fmt::format(
            "the residual asks for {} beyond {} null bound: a fit can only end at the null value",
            join(held), held.size() == 1 ? "its" : "their");
      Eigen::VectorXd typical_shift = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(candidate.parameters.size()));
      bool has_typical = false;
      for (std::size_t k = 0; k < candidate.parameters.size(); ++k)
        if (std::isfinite(candidate.parameters[k].typical)) {
          typical_shift[static_cast<Eigen::Index>(k)] = candidate.parameters[k].typical - candidate.parameters[k].null_value;
          has_typical = true;
        }
      if (has_typical) {
        screening.typical_noncentrality = (sensitivity * typical_shift).squaredNorm();
        screening.typical_detection_probability = detection_probability(
            screening.typical_noncentrality, static_cast<int>(candidate.parameters.size()), alpha_per_candidate);
      }
      round.screening.push_back(screening);
    }
    if (round_index == 0) first_raw = raw_sensitivity;
    if (options.screen_past_noise && (at_noise || (round_index == 0 && !options.detection_powers.empty()))) {
      // The level each candidate's score is held to past the noise: the screening's half of the
      // family-wise level, spent exactly on these candidates' signatures (screening_level.hpp).
      // Only where it decides: a round at the noise, and the first round's for the detection limits.
      const ScreeningLevel level =
          family_wise_screening_level(screened_sensitivities, screened_candidates, options.significance / 2.0);
      round.screening_level = level.per_candidate_alpha;
      round.screening_level_bonferroni = level.bonferroni_alpha;
      if (round_index == 0) first_screening_level = level.per_candidate_alpha;
      say(fmt::format("  screening level past the noise: each candidate's p < {:.2g} (the family-wise {:.2g} spent "
                      "on {} candidates' signatures of span {}; Bonferroni {:.2g})",
                      level.per_candidate_alpha, options.significance / 2.0, screened_candidates.size(),
                      level.span_dimension, level.bonferroni_alpha));
    }
    std::stable_sort(round.screening.begin(), round.screening.end(), [](const auto& a, const auto& b) {
      if (a.unavailable.empty() != b.unavailable.empty()) return a.unavailable.empty();
      if (a.infeasible.empty() != b.infeasible.empty()) return a.infeasible.empty();
      return a.feasible_score > b.feasible_score;
    });
    for (const auto& s : round.screening) {
      if (!s.unavailable.empty()) continue;
      say(fmt::format("  screen {:<40} explains {:5.1f}% (score {:.1f}, p = {:.2g}){}", s.effect,
                      100.0 * s.explained_fraction, s.score_statistic, s.p_value,
                      s.infeasible.empty() ? "" : "; infeasible: " + s.infeasible));
    }
    if (at_noise) {
      // screen_past_noise: the residual test found nothing; a candidate's own score may still.
      double best_p = 1.0;
      std::string best;
      for (const auto& s : round.screening)
        if (s.unavailable.empty() && s.infeasible.empty()) {
          const auto it = std::find_if(candidates.begin(), candidates.end(),
                                       [&](const EffectSpec& c) { return c.name == s.effect; });
          const double p = chi_square_upper_tail(s.feasible_score, static_cast<int>(it->parameters.size()));
          if (p < best_p) best_p = p, best = s.effect;
        }
      const double screening_level = round.screening_level;
      if (best_p >= screening_level) {
        round.decision = fmt::format(
            "residual is at the noise level (chi-square {:.1f} on {} dof, p = {:.3g} > {:.3g}) and no candidate's "
            "score is significant (best {}, p = {:.2g} >= {:.2g}): no further effect detected",
            round.chi_square, round.degrees_of_freedom, round.p_value, residual_level, best.empty() ? "none" : best,
            best_p, screening_level);
        say("  " + round.decision);
        result.rounds.push_back(round);
        stopped_at_noise = true;
        break;
      }
      say(fmt::format("  the residual test finds nothing (p = {:.3g}), but {}'s score does (p = {:.2g} < {:.2g})",
                      round.p_value, best, best_p, screening_level));
    }

    // 2. Fit the best feasible candidates together with what is already in the model; a fit
    // that ends unconverged is restarted, and reported without standard errors if it never converges.
    const HeldOut current_held_out = held_out_error(residual, active_jacobian, observations, options);
    round.held_out_channel_rms = current_held_out.channel_rms;
    auto spec_of = [&](const std::string& name) {
      return &*std::find_if(candidates.begin(), candidates.end(), [&](const auto& c) { return c.name == name; });
    };
    // The layout of the active effects and the new ones; `firsts` receives where each new one starts.
    auto layout_with = [&](const std::vector<const EffectSpec*>& news, std::vector<std::size_t>& firsts) {
      ParameterLayout layout = active;
      for (const EffectSpec* spec : news) {
        firsts.push_back(layout.size());
        layout.add(spec);
      }
      return layout;
    };
    struct FitRun {
      FitState state;
      int starts = 0;
      std::string failure;  // the forward model failed
    };
    // Fits the new effects (one, or two together) with the active ones. Forward runs only: it
    // changes nothing shared, so the fits of a round run at the same time.
    auto run_fit = [&](const std::vector<const EffectSpec*>& news) -> FitRun {
      std::vector<std::size_t> firsts;
      const ParameterLayout layout = layout_with(news, firsts);
      Eigen::MatrixXd start_jacobian = active_jacobian;
      for (const EffectSpec* spec : news) {
        const Eigen::MatrixXd& raw = raw_sensitivity.at(spec->name);
        Eigen::MatrixXd grown(raw.rows(), start_jacobian.cols() + raw.cols());
        grown << start_jacobian, raw;
        start_jacobian = std::move(grown);
      }
      const std::size_t first = firsts.front();
      FitRun run;
      FitState& state = run.state;
      try {
        state = fit_parameters(problem, layout, layout.flatten(result.final_values), result.final_values, options,
                               &start_jacobian);
        run.starts = 1;
        DiagnosisOptions exact = options;
        exact.broyden = false;
        for (int start = 1; start < options.fit_starts && !state.converged; ++start) {
          const Eigen::VectorXd from = start == 1 ? state.theta : restart_point(layout, state.theta, first);
          FitState again = fit_parameters(problem, layout, from, result.final_values, exact, nullptr);
          ++run.starts;
          const bool better = again.converged || again.residual.squaredNorm() < state.residual.squaredNorm();
          const int iterations = state.iterations + again.iterations;
          const int evaluations = state.evaluations + again.evaluations;
          if (better) state = std::move(again);
          state.iterations = iterations;
          state.evaluations = evaluations;
        }
      } catch (const std::exception& e) {
        run.failure = e.what();
      }
      return run;
    };
    // Judges a finished fit and records it in the round; false when the forward model failed (a
    // single effect is then unavailable).
    auto record_fit = [&](const std::vector<const EffectSpec*>& news, FitRun run) -> bool {
      std::vector<std::size_t> firsts;
      const ParameterLayout layout = layout_with(news, firsts);
      std::size_t new_parameters = 0;
      for (const EffectSpec* spec : news) new_parameters += spec->parameters.size();
      FitResult fit;
      for (const EffectSpec* spec : news) {
        fit.effects.push_back(spec->name);
        fit.effect += (fit.effect.empty() ? "" : " + ") + spec->name;
      }
      if (!run.failure.empty()) {
        say(fmt::format("  fit    {:<40} failed: {}", fit.effect, run.failure));
        if (news.size() == 1) unavailable.insert(news.front()->name);
        return false;
      }
      const FitState& state = run.state;
      const int starts = run.starts;
      fit.values = layout.unflatten(state.theta, result.final_values);
      for (const EffectSpec* spec : news)
        for (double v : fit.values.at(spec->name)) fit.effect_values.push_back(v);
      fit.chi_square = state.residual.squaredNorm();
      fit.chi_square_drop = round.chi_square - fit.chi_square;
      fit.drop_p_value = chi_square_upper_tail(fit.chi_square_drop, static_cast<int>(new_parameters));
      fit.aic = fit.chi_square + 2.0 * static_cast<double>(layout.size());
      fit.bic = fit.chi_square + log_n(n) * static_cast<double>(layout.size());
      const HeldOut held_out = held_out_error(state.residual, state.jacobian, observations, options);
      fit.held_out_rms = held_out.rms;
      fit.held_out_channel_rms = held_out.channel_rms;
      fit.channel_change_noncentrality = channel_noncentrality(state.residual, residual, observations);
      fit.iterations = state.iterations;
      fit.forward_evaluations = state.evaluations;
      fit.converged = state.converged;
      fit.starts = starts;
      double weakest_wald_p = 0.0;
      std::string weakest;
      if (fit.converged) {
        // Model error (a residual above the noise) widens the uncertainty: scale the covariance
        // by the reduced chi-square when it exceeds 1.
        const double dof = degrees_of_freedom(observations, static_cast<int>(layout.size()));
        // One new effect: its distance from the null by the likelihood ratio (the round's model is
        // the fit with it at its null), scaled as the covariance is. Unlike the Wald statistic it
        // does not depend on how the effect is parametrised: a saturating one (boundary springs
        // past their first stiffness) has a flat chi-square at its fitted value, a large standard
        // error there and a small Wald statistic, however clearly the data refuse its null.
        fit.null_distance_statistic = fit.chi_square_drop / std::max(1.0, fit.chi_square / dof);
        fit.null_distance_p_value =
            chi_square_upper_tail(fit.null_distance_statistic, static_cast<int>(new_parameters));
        const Eigen::MatrixXd covariance =
            pseudo_inverse_normal(state.jacobian) * std::max(1.0, fit.chi_square / dof);
        // Every new effect must be away from its null value on its own.
        for (std::size_t e = 0; e < news.size(); ++e) {
          const EffectSpec& spec = *news[e];
          const auto k = static_cast<Eigen::Index>(spec.parameters.size());
          const auto f = static_cast<Eigen::Index>(firsts[e]);
          Eigen::VectorXd offset(k);
          const std::vector<double>& v = fit.values.at(spec.name);
          for (Eigen::Index j = 0; j < k; ++j) {
            fit.standard_errors.push_back(std::sqrt(std::max(0.0, covariance(f + j, f + j))));
            offset[j] = v[static_cast<std::size_t>(j)] - spec.parameters[static_cast<std::size_t>(j)].null_value;
          }
          Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(covariance.block(f, f, k, k));
          const Eigen::VectorXd values = eigen.eigenvalues();
          const double cutoff = 1e-12 * std::max(values.maxCoeff(), 1e-300);
          const Eigen::VectorXd rotated = eigen.eigenvectors().transpose() * offset;
          double wald = 0.0;
          for (Eigen::Index j = 0; j < k; ++j)
            if (values[j] > cutoff) wald += rotated[j] * rotated[j] / values[j];
          const double p = chi_square_upper_tail(wald, static_cast<int>(k));
          if (e == 0 || p > weakest_wald_p) {
            weakest_wald_p = p;
            fit.wald_statistic = wald;
            fit.wald_p_value = p;
            weakest = spec.name;
          }
        }
      }
      for (const EffectSpec* spec : news) {
        const std::vector<double>& v = fit.values.at(spec->name);
        for (std::size_t k = 0; k < spec->parameters.size(); ++k) {
          const EffectParameter& p = spec->parameters[k];
          const double tolerance = 1e-6 * (p.upper - p.lower);
          if (v[k] != p.null_value && (v[k] <= p.lower + tolerance || v[k] >= p.upper - tolerance)) fit.at_range_edge = true;
        }
      }
      // Every channel the correction moves enough to judge must be predicted better held-out.
      std::vector<std::string> better_channels;
      for (const auto& [channel, lambda] : fit.channel_change_noncentrality) {
        if (lambda < options.judged_channel_noncentrality) continue;
        const auto before = current_held_out.channel_rms.find(channel);
        const auto after = fit.held_out_channel_rms.find(channel);
        if (before == current_held_out.channel_rms.end() || after == fit.held_out_channel_rms.end()) continue;
        (after->second < before->second ? better_channels : fit.worse_channels).push_back(channel);
      }
      if (!fit.converged)
        fit.rejected = fmt::format("did not converge ({} iterations from {} starts): unavailable", fit.iterations,
                                   fit.starts);
      else if (fit.drop_p_value >= alpha_per_candidate)
        fit.rejected = fmt::format("chi-square drop {:.1f} not significant (p = {:.2g})", fit.chi_square_drop,
                                   fit.drop_p_value);
      else if (!fit.worse_channels.empty())
        fit.rejected = fmt::format("explains the {} but not the {}",
                                   better_channels.empty() ? std::string("total chi-square") : join(better_channels, " and "),
                                   join(fit.worse_channels, " and "));
      else if (news.size() == 1 && fit.null_distance_p_value >= alpha_per_candidate)
        fit.rejected = fmt::format(
            "fitted value within its own uncertainty of the null value (chi-square drop {:.2f}, {:.2f} over the "
            "reduced chi-square, p = {:.2g})",
            fit.chi_square_drop, fit.null_distance_statistic, fit.null_distance_p_value);
      else if (news.size() > 1 && fit.wald_p_value >= alpha_per_candidate)
        fit.rejected = fmt::format("{}fitted value within its own uncertainty of the null value (Wald {:.2f}, p = {:.2g})",
                                   weakest + ": ", fit.wald_statistic, fit.wald_p_value);
      else if (fit.held_out_rms >= current_held_out.rms)
        fit.rejected = fmt::format("held-out prediction {:.3f} sigma not better than {:.3f}", fit.held_out_rms,
                                   current_held_out.rms);
      std::string channels;
      for (const auto& [channel, rms] : fit.held_out_channel_rms)
        channels += fmt::format("{}{} {:.3f}", channels.empty() ? "" : ", ", channel, rms);
      say(fmt::format("  fit    {:<40} chi-square {:.1f} (drop {:.1f}), held-out {:.3f} sigma ({}), AIC {:.1f}, "
                      "{} forward evaluations{}",
                      fit.effect, fit.chi_square, fit.chi_square_drop, fit.held_out_rms, channels, fit.aic,
                      fit.forward_evaluations,
                      fit.rejected.empty() ? "" : "; " + fit.rejected));
      round.fits.push_back(std::move(fit));
      return true;
    };
    // 3. Choose among eligible fits (converged, significant, away from the null value, better
    // held-out on every judged channel and in total); a fit on its range edge only as a last resort.
    auto choose = [&]() -> const FitResult* {
      std::stable_sort(round.fits.begin(), round.fits.end(),
                       [](const auto& a, const auto& b) { return a.held_out_rms < b.held_out_rms; });
      for (bool allow_edge : {false, true})
        for (const auto& fit : round.fits)
          if ((!fit.at_range_edge || allow_edge) && fit.rejected.empty()) return &fit;
      return nullptr;
    };

    std::vector<const EffectSpec*> feasible;
    for (const auto& screened : round.screening)
      if (screened.unavailable.empty() && screened.infeasible.empty()) feasible.push_back(spec_of(screened.effect));
    // Runs the fits at the same time and records them in the order given.
    auto fit_all = [&](const std::vector<std::vector<const EffectSpec*>>& jobs) {
      std::vector<FitRun> runs(jobs.size());
      run_all(jobs.size(), problem.threads(), [&](std::size_t i) { runs[i] = run_fit(jobs[i]); });
      for (std::size_t i = 0; i < jobs.size(); ++i) record_fit(jobs[i], std::move(runs[i]));
    };
    std::vector<std::vector<const EffectSpec*>> single_jobs;
    for (const EffectSpec* spec : feasible) {
      if (single_jobs.size() >= static_cast<std::size_t>(options.fits_per_round)) break;
      if (unavailable.count(spec->name)) continue;
      single_jobs.push_back({spec});
    }
    fit_all(single_jobs);
    const FitResult* winner = choose();
    // No single effect qualifies although some explain part of the residual: two missing effects
    // can each take up the dominant channel (the force) at the price of another (the markers).
    // Every pair of feasible candidates is screened jointly (the score of both sensitivities
    // together, no forward run), and the pairs that screen best together are fitted. The two
    // singles' ranks do not tell: each single screens on the force, which any stiffness explains,
    // while the pair that also explains the markers can be made of two low-ranked singles.
    bool single_significant = false;
    for (const auto& fit : round.fits) single_significant |= fit.converged && fit.drop_p_value < alpha_per_candidate;
    if (!winner && single_significant && options.pair_fits > 0) {
      std::vector<const EffectSpec*> pool;
      for (const EffectSpec* spec : feasible)
        if (!unavailable.count(spec->name)) pool.push_back(spec);
      struct PairScreen {
        ScreeningResult screening;
        const EffectSpec* a;
        const EffectSpec* b;
      };
      std::vector<PairScreen> pairs;
      for (std::size_t a = 0; a < pool.size(); ++a)
        for (std::size_t b = a + 1; b < pool.size(); ++b) {
          const Eigen::MatrixXd& ra = raw_sensitivity.at(pool[a]->name);
          const Eigen::MatrixXd& rb = raw_sensitivity.at(pool[b]->name);
          Eigen::MatrixXd joint(ra.rows(), ra.cols() + rb.cols());
          joint << ra, rb;
          EffectSpec both{pool[a]->name + " + " + pool[b]->name, "", pool[a]->parameters};
          both.parameters.insert(both.parameters.end(), pool[b]->parameters.begin(), pool[b]->parameters.end());
          std::vector<std::string> held;
          PairScreen pair{{}, pool[a], pool[b]};
          pair.screening.effect = both.name;
          pair.screening.feasible_score = feasible_score(project_out(joint, active_jacobian), residual, both, held);
          pair.screening.score_statistic = pair.screening.feasible_score;
          pair.screening.p_value =
              chi_square_upper_tail(pair.screening.feasible_score, static_cast<int>(both.parameters.size()));
          pair.screening.explained_fraction = pair.screening.feasible_score / std::max(round.chi_square, 1e-300);
          if (!held.empty()) pair.screening.infeasible = "held at the null bound: " + join(held);
          pairs.push_back(std::move(pair));
        }
      std::stable_sort(pairs.begin(), pairs.end(), [](const auto& x, const auto& y) {
        return x.screening.feasible_score > y.screening.feasible_score;
      });
      std::vector<std::vector<const EffectSpec*>> pair_jobs;
      for (const PairScreen& pair : pairs) {
        const bool fitted = pair_jobs.size() < static_cast<std::size_t>(options.pair_fits);
        say(fmt::format("  pair   {:<60} explains {:9.5f}% jointly{}", pair.screening.effect,
                        100.0 * pair.screening.explained_fraction, fitted ? "; fitted" : ""));
        if (fitted) pair_jobs.push_back({pair.a, pair.b});
        round.pair_screening.push_back(pair.screening);
      }
      fit_all(pair_jobs);
      winner = choose();
    }
    if (!winner) {
      std::string reasons;
      for (const auto& fit : round.fits) reasons += fmt::format("; {} {}", fit.effect, fit.rejected);
      round.decision = fmt::format(
          "no candidate explains the residual (held-out {:.3f} sigma now){}: nothing added", current_held_out.rms,
          round.fits.empty() ? std::string("; no feasible candidate to fit") : reasons);
      say("  " + round.decision);
      result.rounds.push_back(round);
      break;
    }
    round.winner = winner->effect;
    for (const auto& fit : round.fits) {
      if (fit.effect != winner->effect && fit.rejected.empty() && std::abs(fit.aic - winner->aic) < 2.0)
        round.indistinguishable.push_back(fit.effect);
    }
    round.decision = fmt::format("added {} (held-out {:.3f} sigma, was {:.3f}; chi-square {:.1f} -> {:.1f})",
                                 winner->effect, winner->held_out_rms, current_held_out.rms,
                                 round.chi_square, winner->chi_square);
    say("  " + round.decision);

    for (const std::string& name : winner->effects) {
      active.add(spec_of(name));
      used.insert(name);
      result.added_effects.push_back(name);
    }
    result.final_values = winner->values;
    residual = problem.residual(result.final_values);
    active_jacobian = problem.jacobian(active, active.flatten(result.final_values), result.final_values, residual);
    if (options.backward_step) {
      const std::vector<std::string> just_added = winner->effects;
      backward_steps(problem, observations, options, alpha_per_candidate, just_added, active, result, residual,
                     active_jacobian, round, say);
    }
    result.rounds.push_back(std::move(round));
  }

  result.final_chi_square = residual.squaredNorm();
  const int final_dof = static_cast<int>(std::lround(degrees_of_freedom(observations, static_cast<int>(active.size()))));
  if (!options.detection_powers.empty()) {
    // Against the model as given: its runs are the cheap ones (no effect fitted yet, e.g. no
    // neo-Hookean law in every run) and the first screening's sensitivities serve as the tangents.
    // Whether an effect is seen is decided by its own score test when screening past the noise,
    // otherwise by the residual test, which has to fire before any candidate is fitted.
    const int first_dof = static_cast<int>(std::lround(degrees_of_freedom(observations, 0)));
    const double score_level = first_screening_level;  // as the screening past the noise uses it
    result.detection_test = options.screen_past_noise
                                ? fmt::format("each candidate's score test at p < {:.2g}", score_level)
                                : fmt::format("the residual test (chi-square on {} dof) at p < {:.2g}", first_dof,
                                              options.significance);
    const auto test = [&](const EffectSpec& c) {
      return options.screen_past_noise ? DetectionTest{static_cast<int>(c.parameters.size()), score_level}
                                       : DetectionTest{first_dof, options.significance};
    };
    detection_limits_as_given(problem, candidates, unavailable, first_residual, first_raw, test,
                              options.screen_past_noise, options.detection_powers, result);
  }
  result.final_p_value = residual_p_value(residual, observations, static_cast<int>(active.size()), options.per_channel_test);
  result.channel_rms_after = channel_rms(residual, observations);
  result.forward_evaluations = problem.evaluations.load();
  result.unexplained = !stopped_at_noise && result.final_p_value <= options.significance;
  std::string added =
      result.added_effects.empty() ? std::string("nothing added") : "added " + join(result.added_effects);
  if (!result.removed_effects.empty())
    added += fmt::format(" ({} added on the way and removed by the backward step)", join(result.removed_effects));
  if (result.unexplained) {
    result.conclusion = fmt::format(
        "{}; the residual is not explained by the library: chi-square {:.1f} on {} dof (p = {:.3g}) is still "
        "above the noise{}",
        added, result.final_chi_square, final_dof, result.final_p_value,
        static_cast<int>(result.rounds.size()) >= options.max_rounds && !result.rounds.back().winner.empty()
            ? fmt::format(" after {} rounds", options.max_rounds)
            : std::string());
  } else if (result.added_effects.empty()) {
    result.conclusion = result.rounds.empty() ? "no rounds run" : result.rounds.back().decision;
  } else {
    result.conclusion = fmt::format("{}; final chi-square {:.1f} on {} dof (p = {:.3g})", added,
                                    result.final_chi_square, final_dof, result.final_p_value);
  }
  return result;
}

namespace {
nlohmann::json values_json(const EffectValues& values) {
  nlohmann::json out = nlohmann::json::object();
  for (const auto& [name, v] : values) out[name] = v;
  return out;
}

nlohmann::json finite_or_null(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(); }

nlohmann::json detection_limits_json(const std::map<std::string, std::vector<DetectionLimit>>& limits) {
  nlohmann::json out = nlohmann::json::object();
  for (const auto& [effect, list] : limits) {
    nlohmann::json entries = nlohmann::json::array();
    for (const auto& d : list)
      entries.push_back({{"parameter", d.parameter},
                         {"power", d.power},
                         {"noncentrality_needed", d.noncentrality_needed},
                         {"shift", finite_or_null(d.shift)},
                         {"lower_value", finite_or_null(d.lower_value)},
                         {"upper_value", finite_or_null(d.upper_value)}});
    out[effect] = entries;
  }
  return out;
}
}  // namespace

nlohmann::json to_json(const DiagnosisResult& result) {
  nlohmann::json rounds = nlohmann::json::array();
  for (const auto& round : result.rounds) {
    nlohmann::json screening = nlohmann::json::array();
    for (const auto& s : round.screening)
    {
      nlohmann::json entry = {{"effect", s.effect},
                              {"score_statistic", s.score_statistic},
                              {"p_value", s.p_value},
                              {"explained_fraction", s.explained_fraction},
                              {"feasible_score", s.feasible_score}};
      if (std::isfinite(s.typical_noncentrality)) {
        entry["typical_noncentrality"] = s.typical_noncentrality;
        entry["typical_detection_probability"] = s.typical_detection_probability;
      }
      if (!s.unavailable.empty()) entry["unavailable"] = s.unavailable;
      if (!s.infeasible.empty()) entry["infeasible"] = s.infeasible;
      screening.push_back(entry);
    }
    nlohmann::json fits = nlohmann::json::array();
    for (const auto& f : round.fits)
      fits.push_back({{"effect", f.effect},
                      {"effects", f.effects},
                      {"values", f.effect_values},
                      {"standard_errors", f.standard_errors},
                      {"chi_square", f.chi_square},
                      {"chi_square_drop", f.chi_square_drop},
                      {"drop_p_value", f.drop_p_value},
                      {"wald_statistic", f.wald_statistic},
                      {"wald_p_value", f.wald_p_value},
                      {"null_distance_statistic", f.null_distance_statistic},
                      {"null_distance_p_value", f.null_distance_p_value},
                      {"aic", f.aic},
                      {"bic", f.bic},
                      {"held_out_rms_sigma", f.held_out_rms},
                      {"held_out_channel_rms_sigma", f.held_out_channel_rms},
                      {"channel_change_noncentrality", f.channel_change_noncentrality},
                      {"worse_channels", f.worse_channels},
                      {"iterations", f.iterations},
                      {"forward_evaluations", f.forward_evaluations},
                      {"starts", f.starts},
                      {"converged", f.converged},
                      {"at_range_edge", f.at_range_edge},
                      {"rejected", f.rejected}});
    nlohmann::json pair_screening = nlohmann::json::array();
    for (const auto& s : round.pair_screening) {
      nlohmann::json entry = {{"effect", s.effect}, {"feasible_score", s.feasible_score},
                              {"explained_fraction", s.explained_fraction}, {"p_value", s.p_value}};
      if (!s.infeasible.empty()) entry["held"] = s.infeasible;
      pair_screening.push_back(entry);
    }
    nlohmann::json backward = nlohmann::json::array();
    for (const auto& b : round.backward) {
      backward.push_back({{"effect", b.effect},
                          {"converged", b.converged},
                          {"chi_square_without", b.chi_square_without},
                          {"chi_square_increase", b.chi_square_increase},
                          {"increase_p_value", b.increase_p_value},
                          {"p_value_without", b.p_value_without},
                          {"values_without", values_json(b.values)},
                          {"removed", b.removed},
                          {"decision", b.decision}});
    }
    rounds.push_back({{"chi_square", round.chi_square},
                      {"degrees_of_freedom", round.degrees_of_freedom},
                      {"p_value", round.p_value},
                      {"held_out_channel_rms_sigma", round.held_out_channel_rms},
                      {"screening", screening},
                      {"pair_screening", pair_screening},
                      {"fits", fits},
                      {"winner", round.winner},
                      {"indistinguishable", round.indistinguishable},
                      {"decision", round.decision},
                      {"backward", backward}});
    if (std::isfinite(round.screening_level)) {
      rounds.back()["screening_level_p"] = round.screening_level;
      rounds.back()["screening_level_bonferroni_p"] = round.screening_level_bonferroni;
    }
  }
  return {{"rounds", rounds},
          {"added_effects", result.added_effects},
          {"removed_effects", result.removed_effects},
          {"final_values", values_json(result.final_values)},
          {"final_chi_square", result.final_chi_square},
          {"final_p_value", result.final_p_value},
          {"channel_rms_before_sigma", result.channel_rms_before},
          {"channel_rms_after_sigma", result.channel_rms_after},
          {"unexplained", result.unexplained},
          {"detection_test", result.detection_test},
          {"detection_limits", detection_limits_json(result.detection_limits)},
          {"forward_evaluations", result.forward_evaluations},
          {"conclusion", result.conclusion}};
}

}  // namespace prostasim::diagnosis
