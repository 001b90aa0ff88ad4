#include "prostasim/planning/plan_execution.hpp"

#include <cmath>

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::planning {

namespace {

double number_at(const nlohmann::json& j, const std::string& key, const std::string& where) {
  PROSTASIM_CHECK(j.contains(key) && j[key].is_number() && std::isfinite(j[key].get<double>()), pipeline::InputError,
                  fmt::format("{}: \"{}\" is missing or not a finite number", where, key));
  return j[key].get<double>();
}

nlohmann::json vec(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

}  // namespace

std::vector<PlannedInsertion> read_plan_file(const std::filesystem::path& path) {
  const nlohmann::json j = pipeline::read_json_file(path);
  PROSTASIM_CHECK(j.is_object() && j.value("format", "") == "prostasim-plan" && j.contains("plans") && j["plans"].is_array(),
                  pipeline::InputError, fmt::format("{}: not a plan.json of prostasim-plan (format, plans)", path.string()));
  std::vector<PlannedInsertion> out;
  for (std::size_t i = 0; i < j["plans"].size(); ++i) {
    const nlohmann::json& p = j["plans"][i];
    const std::string where = fmt::format("{}: plans[{}]", path.string(), i);
    PROSTASIM_CHECK(p.contains("target") && p["target"].is_string() && p.contains("target_ras_mm") &&
                        p["target_ras_mm"].is_array() && p["target_ras_mm"].size() == 3 && p.contains("variables"),
                    pipeline::InputError, fmt::format("{}: needs target, target_ras_mm and variables", where));
    PlannedInsertion planned;
    planned.target.name = p["target"].get<std::string>();
    for (int k = 0; k < 3; ++k) {
      PROSTASIM_CHECK(p["target_ras_mm"][k].is_number(), pipeline::InputError, fmt::format("{}: target_ras_mm", where));
      planned.target.position_ras_mm[k] = p["target_ras_mm"][k].get<double>();
    }
    const nlohmann::json& v = p["variables"];
    for (int k = 0; k < plan_variable_count; ++k) planned.plan[k] = number_at(v, variable_name(k), where + ".variables");
    if (v.contains("turn_at_depth_mm") && !v["turn_at_depth_mm"].is_null())
      planned.plan.turn_at_depth_mm = number_at(v, "turn_at_depth_mm", where + ".variables");
    out.push_back(planned);
  }
  PROSTASIM_CHECK(!out.empty(), pipeline::InputError, fmt::format("{}: no plans", path.string()));
  return out;
}

std::vector<PlanExecution> execute_plans(PlanningForward& forward, const std::vector<PlannedInsertion>& plans) {
  std::vector<contact::EmbeddedPoint> targets;
  for (const auto& p : plans) targets.push_back(embed_target(forward.model(), forward.locator(), p.target, "plan"));
  std::vector<PlanExecution> out;
  for (std::size_t i = 0; i < plans.size(); ++i) out.push_back({plans[i], forward.run(plans[i].plan, targets[i])});
  return out;
}

nlohmann::json to_json(const std::vector<PlanExecution>& executions) {
  nlohmann::json list = nlohmann::json::array();
  double sum2 = 0.0, worst = 0.0;
  for (const auto& e : executions) {
    list.push_back({{"target", e.planned.target.name},
                    {"variables", to_json(e.planned.plan)},
                    {"tip_mm", vec(e.outcome.tip_mm)},
                    {"target_deformed_mm", vec(e.outcome.target_mm)},
                    {"error_mm", e.error_mm()},
                    {"unconverged_gauss_seidel_steps", e.outcome.unconverged_steps}});
    sum2 += e.error_mm() * e.error_mm();
    worst = std::max(worst, e.error_mm());
  }
  const double n = static_cast<double>(std::max<std::size_t>(1, executions.size()));
  return {{"format", "prostasim-plan-execution"}, {"executions", list}, {"rms_error_mm", std::sqrt(sum2 / n)},
          {"max_error_mm", worst}};
}

}  // namespace prostasim::planning
