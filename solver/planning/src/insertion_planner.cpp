#include "prostasim/planning/insertion_planner.hpp"

#include <algorithm>
#include <cmath>
#include <optional>

#include <Eigen/Dense>
#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/timing.hpp"

namespace prostasim::planning {

namespace {

// Finite-difference steps per variable (mm, deg, mm, deg): large enough to stay above the path's
// discretisation noise (0.5 mm path points), small against the ranges.
double difference_step(int variable) {
  switch (variable) {
    case offset_along:
    case offset_lateral: return 0.5;
    case tilt_along:
    case tilt_lateral: return 0.5;
    case depth: return 0.5;
    case bevel: return 10.0;
    default: return 1.0;
  }
}

// A margin counts as kept within this slack (the penalty rows leave micrometres).
constexpr double kMarginSlackMm = 0.05;

struct Evaluation {
  Eigen::VectorXd residual;  // miss (3), margin violations, regularisation
  InsertionOutcome outcome;
};

double violation(const InsertionOutcome& o) {
  double v = 0.0;
  for (const auto& c : o.clearances) v = std::max(v, c.margin_mm - c.clearance_mm);
  return v;
}

}  // namespace

namespace {

// One target's search, in the order plan_insertion() runs it: the straight line to the
// undeformed target, Levenberg-Marquardt on finite-difference / Broyden Jacobians, the verdict.
class PlanSearch {
 public:
  PlanSearch(PlanningForward& forward, const PlanningTarget& target, PlanResult& result)
      : forward_(forward),
        s_(forward.scenario().planning),
        frame_(forward.frame()),
        needle_length_mm_(forward.scenario().scenario.needle.length_mm),
        result_(result),
        embedded_(embed_target(forward.model(), forward.locator(), target, "targets")) {}

  // 1. The straight line to the undeformed target, its depth within the needle's length; chooses
  // the variables the search moves.
  PlanVariables straight_line_start() {
    PlanVariables x = straight_line_plan(frame_, s_, result_.target.position_ras_mm, s_.bevel_deg);
    PlanVariables q = x;
    q[depth] = s_.depth_mm.lo;
    double gap = 0.0;
    try {
      gap = forward_.gap_mm(q);
    } catch (const pipeline::InputError&) {
    }
    x[depth] = std::max(s_.depth_mm.lo, std::min(x[depth] - gap, depth_limit(x)));
    const Eigen::Vector3d r0 = result_.target.position_ras_mm - frame_.centre;
    result_.active.push_back(s_.offset_along_mm.contains(r0.dot(frame_.along)) ? offset_along : tilt_along);
    result_.active.push_back(s_.offset_lateral_mm.contains(r0.dot(frame_.lateral)) ? offset_lateral : tilt_lateral);
    result_.active.push_back(depth);
    if (s_.steer_bevel) result_.active.push_back(bevel);
    n_ = static_cast<int>(result_.active.size());
    regularise_ = n_ > 3;
    start_ = x;
    return x;
  }

  // The straight line's run; nullopt (with the reason in result.binding) when the instrument
  // cannot run it at all from this guide.
  std::optional<Evaluation> run_straight_line(const PlanVariables& x) {
    try {
      std::optional<Evaluation> e = evaluate(x);
      if (!e) {
        forward_.run(x, embedded_);  // throws the reason evaluate() swallowed
        throw pipeline::InternalError("the straight-line run failed once and then ran");
      }
      return e;
    } catch (const pipeline::InputError& e) {
      // Not bad input: this target cannot be reached by the instrument from this guide.
      result_.binding.push_back(fmt::format("the straight-line insertion cannot be run: {}", e.what()));
      return std::nullopt;
    }
  }

  // 2. Levenberg-Marquardt from x; returns the iterations taken, leaves the best plan in x.
  int levenberg_marquardt(PlanVariables& x, std::optional<Evaluation>& current) {
    Eigen::MatrixXd J;
    bool fresh = false;
    double mu = 1e-4;
    int iteration = 0;
    while (!done(*current) && iteration < s_.max_iterations) {
      if (J.size() == 0) {
        J = jacobian(x, *current);
        fresh = true;
      }
      ++iteration;
      const Eigen::MatrixXd A = J.transpose() * J;
      const Eigen::VectorXd g = J.transpose() * current->residual;
      Eigen::MatrixXd M = A;
      for (int i = 0; i < n_; ++i) M(i, i) += mu * std::max(A(i, i), 1e-12);
      const Eigen::VectorXd step = M.ldlt().solve(-g);
      PlanVariables trial = x;
      Eigen::VectorXd moved(n_);
      for (int i = 0; i < n_; ++i) {
        const int v = result_.active[i];
        trial[v] = variable_range(s_, v).clamp(x[v] + step[i]);
      }
      trial[depth] = std::max(s_.depth_mm.lo, std::min(trial[depth], depth_limit(trial)));
      for (int i = 0; i < n_; ++i) moved[i] = trial[result_.active[i]] - x[result_.active[i]];
      PlanIteration record{iteration, current->outcome.miss_mm().norm(), current->residual.norm(), false, mu};
      if (moved.norm() < 1e-9) {
        result_.history.push_back(record);
        if (fresh) break;  // held at the bounds: nothing left to move
        J = jacobian(x, *current);
        fresh = true;
        continue;
      }
      std::optional<Evaluation> e = evaluate(trial);
      if (e && e->residual.norm() < current->residual.norm()) {
        // Broyden's rank-one update keeps the Jacobian without new differences.
        J += ((e->residual - current->residual) - J * moved) * moved.transpose() / moved.squaredNorm();
        fresh = false;
        x = trial;
        current = std::move(e);
        mu = std::max(mu / 4.0, 1e-8);
        record.accepted = true;
        record.miss_mm = current->outcome.miss_mm().norm();
        record.residual_mm = current->residual.norm();
      } else {
        mu *= 8.0;
        if (!fresh) {
          J = jacobian(x, *current);
          fresh = true;
        } else if (mu > 1e6) {
          result_.history.push_back(record);
          break;
        }
      }
      result_.history.push_back(record);
    }
    return iteration;
  }

  // 3. The verdict: reached, or unreachable with what binds.
  void verdict(const PlanVariables& x, int iterations) {
    for (int v : result_.active) {
      const Range range = variable_range(s_, v);
      const bool low = std::abs(x[v] - range.lo) < 1e-9, high = std::abs(x[v] - range.hi) < 1e-9;
      if (v == depth && !high && std::abs(x[v] - depth_limit(x)) < 1e-6)
        result_.at_bounds.push_back(fmt::format("depth_mm at the needle length (gap {:.2f} mm + depth {:.2f} mm = {} mm)",
                                                result_.outcome.gap_mm, x[v], needle_length_mm_));
      else if (low || high)
        result_.at_bounds.push_back(
            fmt::format("{} at its {} bound {}", variable_name(v), low ? "lower" : "upper", low ? range.lo : range.hi));
    }
    result_.reached = result_.miss_mm() <= s_.accept_mm && violation(result_.outcome) <= kMarginSlackMm;
    result_.status = result_.reached ? "reached" : "unreachable";
    if (result_.reached) return;
    result_.binding = result_.at_bounds;
    const std::vector<OrganClearance> at_target = forward_.clearances({result_.target.position_ras_mm});
    for (std::size_t i = 0; i < result_.outcome.clearances.size(); ++i) {
      const OrganClearance& c = result_.outcome.clearances[i];
      if (c.clearance_mm < c.margin_mm + kMarginSlackMm)
        result_.binding.push_back(fmt::format("avoid {}: path clearance {:.2f} mm, margin {} mm{}", c.organ,
                                              c.clearance_mm, c.margin_mm,
                                              at_target[i].clearance_mm < c.margin_mm
                                                  ? fmt::format(" (the target itself is {:.2f} mm from it)",
                                                                at_target[i].clearance_mm)
                                                  : std::string()));
    }
    if (result_.binding.empty())
      result_.binding.push_back(
          fmt::format("none: no constraint binds, the planner stopped after {} iterations", iterations));
  }

 private:
  // The needle's length caps the travel: gap + depth <= length (its base stays out of the tissue).
  double depth_limit(const PlanVariables& p) const {
    PlanVariables q = p;
    q[depth] = s_.depth_mm.lo;
    try {
      return std::min(s_.depth_mm.hi, needle_length_mm_ - forward_.gap_mm(q) - 1e-6);
    } catch (const pipeline::InputError&) {
      return s_.depth_mm.hi;  // the run will say why it cannot start
    }
  }

  // The residual of a trial plan: the miss (3), the margin violations, the regularisation.
  std::optional<Evaluation> evaluate(const PlanVariables& p) const {
    Evaluation e;
    try {
      e.outcome = forward_.run(p, embedded_);
    } catch (const pipeline::InputError&) {
      return std::nullopt;  // a trial outside what the instrument can do (tip in tissue, path leaving the mesh)
    }
    const int m = 3 + static_cast<int>(e.outcome.clearances.size()) + (regularise_ ? n_ : 0);
    e.residual = Eigen::VectorXd::Zero(m);
    e.residual.head<3>() = e.outcome.miss_mm();
    int row = 3;
    for (const auto& c : e.outcome.clearances) e.residual[row++] = std::max(0.0, c.margin_mm - c.clearance_mm);
    if (regularise_)
      for (int i = 0; i < n_; ++i) {
        const int v = result_.active[i];
        e.residual[row++] = 1e-2 * (p[v] - start_[v]) / difference_step(v);
      }
    return e;
  }

  bool done(const Evaluation& e) const {
    return e.outcome.miss_mm().norm() <= s_.tolerance_mm && violation(e.outcome) <= kMarginSlackMm;
  }

  // Forward differences (backward at an upper bound or where the forward step cannot run).
  Eigen::MatrixXd jacobian(const PlanVariables& p, const Evaluation& at) const {
    Eigen::MatrixXd J(at.residual.size(), n_);
    for (int i = 0; i < n_; ++i) {
      const int v = result_.active[i];
      const Range range = variable_range(s_, v);
      double h = difference_step(v);
      if (p[v] + h > (v == depth ? depth_limit(p) : range.hi)) h = -h;
      PlanVariables q = p;
      q[v] += h;
      // Other variables moving the entry change the gap: keep the travel within the needle.
      if (v != depth) q[depth] = std::max(s_.depth_mm.lo, std::min(q[depth], depth_limit(q)));
      std::optional<Evaluation> e = evaluate(q);
      if (!e) {
        q[v] = p[v] - h;
        if (v != depth) q[depth] = std::max(s_.depth_mm.lo, std::min(p[depth], depth_limit(q)));
        h = -h;
        e = evaluate(q);
      }
      if (!e) {  // the instrument cannot move this way at all here: the variable stays
        J.col(i).setZero();
        continue;
      }
      J.col(i) = (e->residual - at.residual) / h;
    }
    return J;
  }

  PlanningForward& forward_;
  const PlanningSettings& s_;
  const GuideFrame& frame_;
  const double needle_length_mm_;
  PlanResult& result_;
  const contact::EmbeddedPoint embedded_;
  int n_ = 0;
  bool regularise_ = false;
  PlanVariables start_{};
};

}  // namespace

PlanResult plan_insertion(PlanningForward& forward, const PlanningTarget& target) {
  pipeline::Stopwatch watch;
  const int runs_before = forward.runs();
  PlanResult result;
  result.target = target;
  PlanSearch search(forward, target, result);
  PlanVariables x = search.straight_line_start();
  result.straight = x;
  std::optional<Evaluation> current = search.run_straight_line(x);
  if (current) {
    result.straight_outcome = current->outcome;
    const int iterations = search.levenberg_marquardt(x, current);
    result.plan = x;
    result.outcome = current->outcome;
    result.iterations = iterations;
    search.verdict(x, iterations);
  } else {
    result.plan = x;
    result.status = "unreachable";
  }
  result.forward_runs = forward.runs() - runs_before;
  result.seconds = watch.seconds();
  return result;
}

namespace {

nlohmann::json vec(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

nlohmann::json outcome_json(const InsertionOutcome& o) {
  nlohmann::json clear = nlohmann::json::array();
  for (const auto& c : o.clearances)
    clear.push_back({{"organ", c.organ}, {"margin_mm", c.margin_mm}, {"clearance_mm", c.clearance_mm}});
  return {{"tip_mm", vec(o.tip_mm)},
          {"target_deformed_mm", vec(o.target_mm)},
          {"target_displacement_mm", vec(o.target_displacement_mm)},
          {"miss_mm", vec(o.miss_mm())},
          {"miss_norm_mm", o.miss_mm().norm()},
          {"tip_start_mm", vec(o.tip_start_mm)},
          {"entry_mm", vec(o.entry_mm)},
          {"gap_mm", o.gap_mm},
          {"depth_reached_mm", o.depth_mm},
          {"clearances", clear},
          {"steps", o.steps},
          {"unconverged_gauss_seidel_steps", o.unconverged_steps}};
}

}  // namespace

nlohmann::json to_json(const PlanResult& r) {
  nlohmann::json active = nlohmann::json::array();
  for (int v : r.active) active.push_back(variable_name(v));
  nlohmann::json history = nlohmann::json::array();
  for (const auto& h : r.history)
    history.push_back({{"iteration", h.iteration}, {"miss_mm", h.miss_mm}, {"residual_mm", h.residual_mm},
                       {"accepted", h.accepted}, {"damping", h.damping}});
  nlohmann::json j = {{"target", r.target.name},
                      {"target_ras_mm", vec(r.target.position_ras_mm)},
                      {"status", r.status},
                      {"reached", r.reached},
                      {"binding_constraints", r.binding},
                      {"variables_at_bounds", r.at_bounds},
                      {"variables", to_json(r.plan)},
                      {"active_variables", active},
                      {"predicted", outcome_json(r.outcome)},
                      {"residual_error_mm", r.miss_mm()},
                      {"straight_line", {{"variables", to_json(r.straight)}, {"predicted", outcome_json(r.straight_outcome)},
                                         {"error_mm", r.straight_miss_mm()}}},
                      {"iterations", r.iterations},
                      {"forward_runs", r.forward_runs},
                      {"wall_s", r.seconds},
                      {"history", history}};
  if (!r.reached && r.outcome.steps > 0) j["closest_reachable_point_mm"] = vec(r.outcome.tip_mm);
  return j;
}

}  // namespace prostasim::planning
