#include "prostasim/diagnosis/indentation_forward.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "forward_worker_pool.hpp"
#include "prostasim/diagnosis/effect_relaxation.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/timing.hpp"
#include "prostasim/scenario/scenario_simulation.hpp"
#include "time_bracket.hpp"

namespace prostasim::diagnosis {

Eigen::Vector3d IndentationPrediction::displacement_at(std::size_t marker, double t) const {
  const auto [k, w] = time_bracket(time_s, t);
  if (w == 0.0) return displacement_mm[k][marker];
  return (1.0 - w) * displacement_mm[k][marker] + w * displacement_mm[k + 1][marker];
}

double IndentationPrediction::force_at(double t) const {
  const auto [k, w] = time_bracket(time_s, t);
  return w == 0.0 ? force_mN[k] : (1.0 - w) * force_mN[k] + w * force_mN[k + 1];
}

double IndentationPrediction::depth_at(double t) const {
  const auto [k, w] = time_bracket(time_s, t);
  return w == 0.0 ? guide_depth_mm[k] : (1.0 - w) * guide_depth_mm[k] + w * guide_depth_mm[k + 1];
}

std::size_t IndentationPrediction::marker_index(int marker_id) const {
  const auto it = std::find(marker_ids.begin(), marker_ids.end(), marker_id);
  PROSTASIM_CHECK(it != marker_ids.end(), pipeline::InputError, fmt::format("the model has no marker {}", marker_id));
  return static_cast<std::size_t>(it - marker_ids.begin());
}

IndentationForward::IndentationForward(const scenario::ScenarioModel& model, const scenario::ScenarioSettings& settings,
                                       std::vector<contact::MarkerDefinition> markers, IndentationForwardOptions options)
    : model_(&model), settings_(settings), markers_(std::move(markers)), options_(options) {
  PROSTASIM_CHECK(options_.time_step_s > 0.0, pipeline::UsageError, "forward time step must be positive");
  PROSTASIM_CHECK(!markers_.empty(), pipeline::InputError, "no markers to predict");
  PROSTASIM_CHECK(settings_.guide.enabled, pipeline::InputError, "the indentation forward model needs the guide");
  const double end = options_.end_time_s > 0.0
                         ? options_.end_time_s
                         : settings_.step_count(scenario::make_guide_trajectory(settings_).end_time_s()) * settings_.time_step_s;
  settings_.duration_s = end;
  settings_.time_step_s = options_.time_step_s;
  settings_.vtu_every = 0;
  settings_.formulation.reset();
  specs_ = indentation_effect_specs(model, options_.interface_pair);
}

IndentationForward::~IndentationForward() = default;

int IndentationForward::use_workers(int workers) {
  workers_.reset();
  if (workers <= 1 || ForwardWorkerPool::process_threads() != 1) return 1;
  workers_ = std::make_unique<ForwardWorkerPool>(workers, [this](const ElasticRunRequest& r) { return simulate(r); });
  return workers;
}

ElasticRunOutcome IndentationForward::simulate(const ElasticRunRequest& request) const {
  scenario::ScenarioModel model = apply_structural_effects(*model_, request.values, specs_, options_.interface_pair);
  if (request.neo_hookean) model = with_neo_hookean_tissue(std::move(model));
  scenario::ScenarioSettings s = settings_;
  s.mode = all_tissue_linear(model) ? scenario::SimulationMode::quasi_static : scenario::SimulationMode::dynamic;
  if (s.mode == scenario::SimulationMode::dynamic && options_.neo_hookean_time_step_s > 0.0) {
    const double steps = s.duration_s / options_.neo_hookean_time_step_s;
    if (std::abs(steps - std::round(steps)) < 1e-9) s.time_step_s = options_.neo_hookean_time_step_s;
  }
  const scenario::SimulationResult r = scenario::run_simulation(model, s, markers_);
  ElasticRunOutcome outcome;
  IndentationPrediction& p = outcome.prediction;
  p.time_s = r.time_s;
  for (const auto& m : r.markers) p.marker_ids.push_back(m.marker.id);
  p.displacement_mm = r.marker_displacement_mm;
  const contact::GuideTrajectory trajectory = scenario::make_guide_trajectory(s);
  p.force_mN.push_back(0.0);
  for (const scenario::StepRecord& step : r.steps) {
    double along = 0.0;
    for (const auto& [name, value] : step.actor_values.at(0))
      if (name == "contact_force_along_travel_mN") along = value;
    p.force_mN.push_back(along);
  }
  for (double t : p.time_s) p.guide_depth_mm.push_back(trajectory.displacement_mm(t));
  PROSTASIM_CHECK(p.force_mN.size() == p.time_s.size(), pipeline::InternalError, "force and time samples differ");
  outcome.unconverged_steps = r.run.unconverged_steps;
  return outcome;
}

const IndentationPrediction& IndentationForward::elastic_run(const EffectValues& values, bool neo_hookean) {
  const std::string key = structural_key(values, specs_) + (neo_hookean ? "|neo_hookean" : "|linear");
  std::promise<IndentationPrediction> promise;
  std::shared_future<IndentationPrediction> pending;
  {
    std::lock_guard<std::mutex> lock(cache_mutex_);
    const auto found = cache_.find(key);
    if (found != cache_.end()) pending = found->second;
    else cache_.emplace(key, promise.get_future().share());
  }
  // Computed or being computed by another caller: wait for it (outside the lock). The map keeps
  // the shared state alive, so the reference stays valid after `pending` is gone.
  if (pending.valid()) return pending.get();

  try {
    pipeline::Stopwatch watch;
    const ElasticRunRequest request{values, neo_hookean};
    ElasticRunOutcome outcome = workers_ ? workers_->run(request) : simulate(request);
    std::lock_guard<std::mutex> lock(cache_mutex_);
    unconverged_ += outcome.unconverged_steps;
    ++runs_;
    seconds_ += watch.seconds();
    promise.set_value(std::move(outcome.prediction));
    return cache_.at(key).get();
  } catch (...) {
    // A failed run is not cached (a later request tries again, as a serial use would); callers
    // already waiting for it get the same error.
    std::lock_guard<std::mutex> lock(cache_mutex_);
    cache_.erase(key);
    promise.set_exception(std::current_exception());
    throw;
  }
}

IndentationPrediction IndentationForward::predict(const EffectValues& values) {
  for (const auto& [name, v] : values) {
    const EffectSpec& spec = find_effect(specs_, name);
    PROSTASIM_CHECK(v.size() == spec.parameters.size(), pipeline::InternalError,
                    fmt::format("{} needs {} values", name, spec.parameters.size()));
  }
  IndentationPrediction p = elastic_run(values, false);
  const auto blend = values.find(effect_names::hyperelastic_material);
  if (blend != values.end() && blend->second.at(0) != 0.0) {
    const double s = blend->second.at(0);
    // The neo-Hookean run's own (coarser) samples, interpolated at the linear run's.
    const IndentationPrediction& c = elastic_run(values, true);
    PROSTASIM_CHECK(c.marker_ids == p.marker_ids, pipeline::InternalError, "neo-Hookean run has other markers");
    for (std::size_t k = 0; k < p.time_s.size(); ++k) {
      const double t = p.time_s[k];
      for (std::size_t m = 0; m < p.marker_ids.size(); ++m)
        p.displacement_mm[k][m] += s * (c.displacement_at(m, t) - p.displacement_mm[k][m]);
      p.force_mN[k] += s * (c.force_at(t) - p.force_mN[k]);
    }
  }
  const auto relaxation = values.find(effect_names::viscoelastic_relaxation);
  if (relaxation != values.end() && relaxation->second.at(1) != 0.0)
    p.force_mN = relax_force(p.time_s, p.force_mN, relaxation->second.at(0), relaxation->second.at(1));
  return p;
}

}  // namespace prostasim::diagnosis
