#pragma once
// The exchange files of a scenario run (all atomic):
//   markers.csv  time_s, marker, x_mm, y_mm, z_mm, dx_mm, dy_mm, dz_mm  (x = reference + d)
//   force.csv    time_s, guide_depth_mm, contact_force_mN, contact_force_along_travel_mN,
//                active_contacts, max_penetration_mm, gs_iterations, gs_residual_mm, gs_converged
//   tip.csv      time_s, depth_mm, x_mm, y_mm, z_mm, rows, max_residual_mm, sum_abs_lambda_mN,
//                shaft_friction_mN  (the needle's tip per step)
//   needle.csv   time_s, node, x_mm, y_mm, z_mm  (the needle's nodes per step)
#include <filesystem>
#include <vector>

#include <nlohmann/json.hpp>

#include <Eigen/Core>

#include "prostasim/contact/marker_embedding.hpp"
#include "prostasim/scenario/needle_actor.hpp"
#include "prostasim/scenario/scenario_runner.hpp"

namespace prostasim::scenario {

void write_markers_csv(const std::filesystem::path& path, const std::vector<double>& time_s,
                       const std::vector<contact::EmbeddedMarker>& markers,
                       const std::vector<std::vector<Eigen::Vector3d>>& displacement_mm);

// One row per step; the actor named `actor` (index into record.actor_values) gives the guide
// columns.
void write_force_csv(const std::filesystem::path& path, const std::vector<StepRecord>& steps, int actor);

void write_tip_csv(const std::filesystem::path& path, const std::vector<NeedleStepValues>& trajectory);

// shapes[k]: the needle's node positions at time_s[k].
void write_needle_csv(const std::filesystem::path& path, const std::vector<double>& time_s,
                      const std::vector<std::vector<Eigen::Vector3d>>& shapes);

// The lines prostasim-simulate prints about a finished run from its summary.json: steps and
// timings, the guide, the needle, each marker's final displacement (stdout), warnings (stderr).
void print_run_summary(const nlohmann::json& summary, int steps);

}  // namespace prostasim::scenario
