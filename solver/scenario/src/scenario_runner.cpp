#include "prostasim/scenario/scenario_runner.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/timing.hpp"

namespace prostasim::scenario {

ScenarioRunner::ScenarioRunner(TissueBackend& tissue, std::vector<ScenarioActor*> actors,
                               contact::GaussSeidelOptions gauss_seidel, ConstraintRoundOptions rounds)
    : tissue_(&tissue), actors_(std::move(actors)), gauss_seidel_(gauss_seidel), rounds_(rounds) {}

fem::SolveSummary ScenarioRunner::initialize(const std::vector<int>& observed_nodes) {
  std::vector<int> constraint, observed = observed_nodes;
  for (ScenarioActor* a : actors_) {
    const auto c = a->constraint_nodes();
    constraint.insert(constraint.end(), c.begin(), c.end());
    const auto o = a->observed_nodes();
    observed.insert(observed.end(), o.begin(), o.end());
  }
  tissue_->declare_nodes(constraint, observed);
  fem::SolveSummary s = tissue_->initialize();
  PROSTASIM_CHECK(s.ok(), pipeline::InternalError,
                  fmt::format("{} tissue: initialisation failed ({}): {}", tissue_->name(),
                              to_string(s.status), s.message));
  for (ScenarioActor* a : actors_) a->initialize(*tissue_);
  return s;
}

StepRecord ScenarioRunner::step() {
  StepRecord record;
  record.step = summary_.steps + 1;
  const double t_next = tissue_->time_s() + tissue_->time_step_s();
  pipeline::Stopwatch clock;
  double constraint = 0.0;

  for (ScenarioActor* a : actors_) a->begin_step(t_next);
  constraint += clock.seconds();
  const double predict_before = tissue_->timings().predict_s;
  record.tissue = tissue_->predict();
  PROSTASIM_CHECK(record.tissue.ok(), pipeline::InternalError,
                  fmt::format("step {} (t = {} s): {} tissue solve failed ({}): {}", record.step,
                              t_next, tissue_->name(), to_string(record.tissue.status),
                              record.tissue.message));
  clock.reset();
  const double predicted = tissue_->timings().predict_s;
  const double correct_before = tissue_->timings().correct_s;

  std::vector<std::pair<int, int>> ranges;  // per actor: first row, count
  Eigen::VectorXd lambda = solve_constraint_round(record, ranges);
  contact::GaussSeidelSummary earlier_rounds = record.gauss_seidel;
  // Nonlinear tissue: the round's correction is linearised with the reference response, and the
  // equilibrium Newton with its forces moves the contact nodes off the rows' solution (at 0.5 s
  // steps the step's contact state lagged the quasi-static path by a first-order error). Repeat
  // the round about each equilibrium until the forces stop moving the contact nodes; actors
  // take only the last round's multipliers. Linear tissue: begin_constraint_round() is false.
  while (record.constraint_rounds < rounds_.max_rounds && tissue_->begin_constraint_round(rounds_)) {
    lambda = solve_constraint_round(record, ranges);
    // The step's Gauss-Seidel is the last round's, but unconverged if any round was, with the
    // worst residual and the most iterations of all rounds and their summed time.
    record.gauss_seidel.seconds += earlier_rounds.seconds;
    record.gauss_seidel.iterations = std::max(record.gauss_seidel.iterations, earlier_rounds.iterations);
    record.gauss_seidel.residual = std::max(record.gauss_seidel.residual, earlier_rounds.residual);
    if (!earlier_rounds.converged) {
      record.gauss_seidel.converged = false;
      record.gauss_seidel.message = earlier_rounds.message;
    }
    earlier_rounds = record.gauss_seidel;
    ++record.constraint_rounds;
    record.round_change_mm = tissue_->constraint_round_change_mm();
    if (record.round_change_mm <= rounds_.tolerance_mm) break;
  }
  for (std::size_t k = 0; k < actors_.size(); ++k)
    actors_[k]->apply_multipliers(*tissue_, lambda.segment(ranges[k].first, ranges[k].second));
  tissue_->commit();
  for (ScenarioActor* a : actors_) a->end_step(*tissue_);
  for (ScenarioActor* a : actors_) record.actor_values.push_back(a->step_values());
  const double correct_s = tissue_->timings().correct_s - correct_before;
  const double tissue_s = tissue_->timings().predict_s - predicted;  // rounds' equilibria, commit
  constraint += clock.seconds() - correct_s - tissue_s;

  record.time_s = tissue_->time_s();
  record.solve_s = (tissue_->timings().predict_s - predict_before) + correct_s;
  record.constraint_s = constraint;

  ++summary_.steps;
  summary_.solve_s += record.solve_s;
  summary_.constraint_s += record.constraint_s;
  summary_.gauss_seidel_s += record.gauss_seidel.seconds;
  summary_.max_rows = std::max(summary_.max_rows, record.rows);
  summary_.max_gs_iterations = std::max(summary_.max_gs_iterations, record.gauss_seidel.iterations);
  summary_.worst_gs_residual_mm = std::max(summary_.worst_gs_residual_mm, record.gauss_seidel.residual);
  if (!record.gauss_seidel.converged) {
    if (summary_.unconverged_steps == 0) summary_.first_unconverged_step = record.step;
    ++summary_.unconverged_steps;
  }
  summary_.constraint_rounds += record.constraint_rounds;
  summary_.max_constraint_rounds = std::max(summary_.max_constraint_rounds, record.constraint_rounds);
  if (record.constraint_rounds > 1 && record.round_change_mm > rounds_.tolerance_mm) ++summary_.round_limited_steps;
  summary_.worst_round_change_mm = std::max(summary_.worst_round_change_mm, record.round_change_mm);
  return record;
}

Eigen::VectorXd ScenarioRunner::solve_constraint_round(StepRecord& record, std::vector<std::pair<int, int>>& ranges) {
  ConstraintAssembly assembly;
  ranges.clear();
  for (ScenarioActor* a : actors_) {
    const int first = assembly.rows();
    a->add_constraints(*tissue_, assembly);
    ranges.emplace_back(first, assembly.rows() - first);
  }
  record.rows = assembly.rows();
  record.gauss_seidel = {};
  const int loads = assembly.loads();
  Eigen::VectorXd lambda = assembly.warm_start();
  if (loads == 0) {
    // W by columns when the tissue has them (most contact rows stay open and their columns are
    // never read); actors' own blocks need the whole W.
    auto columns = record.rows > 0 && assembly.actor_blocks().empty()
                       ? tissue_->compliance_columns(assembly.tissue_terms(), record.rows)
                       : nullptr;
    if (columns) {
      record.gauss_seidel = contact::solve_projected_gauss_seidel(assembly.problem(), *columns, lambda, gauss_seidel_);
    } else if (record.rows > 0) {
      const contact::ConstraintProblem problem =
          assembly.finish(tissue_->compliance(assembly.tissue_terms(), record.rows));
      record.gauss_seidel = contact::solve_projected_gauss_seidel(problem, lambda, gauss_seidel_);
    } else {
      record.gauss_seidel.converged = true;
      record.gauss_seidel.message = "no constraints";
    }
    tissue_->correct(assembly.tissue_terms(), lambda);
    return lambda;
  }
  // Known loads (e.g. shaft friction): one compliance for rows and loads, the rows' free values
  // shifted by the tissue's response to the loads, the loads applied with the rows' forces.
  const int m = record.rows;
  std::vector<TissueTerm> terms = assembly.tissue_terms();
  const std::vector<TissueTerm> load_terms = assembly.load_terms();
  terms.insert(terms.end(), load_terms.begin(), load_terms.end());
  const Eigen::MatrixXd w = tissue_->compliance(terms, m + loads);
  const Eigen::VectorXd& forces = assembly.load_forces();
  if (m > 0) {
    contact::ConstraintProblem problem = assembly.finish(w.topLeftCorner(m, m));
    problem.free_value += w.topRightCorner(m, loads) * forces;
    record.gauss_seidel = contact::solve_projected_gauss_seidel(problem, lambda, gauss_seidel_);
  } else {
    record.gauss_seidel.converged = true;
    record.gauss_seidel.message = "no constraints";
  }
  Eigen::VectorXd all(m + loads);
  all << lambda, forces;
  tissue_->correct(terms, all);
  return lambda;
}

}  // namespace prostasim::scenario
