#include "prostasim/scenario/simulation_output.hpp"

#include <iostream>

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::scenario {

void write_markers_csv(const std::filesystem::path& path, const std::vector<double>& time_s,
                       const std::vector<contact::EmbeddedMarker>& markers,
                       const std::vector<std::vector<Eigen::Vector3d>>& d) {
  PROSTASIM_CHECK(time_s.size() == d.size(), pipeline::InternalError, "marker samples and times differ");
  std::string s = "time_s,marker,x_mm,y_mm,z_mm,dx_mm,dy_mm,dz_mm\n";
  s.reserve(time_s.size() * markers.size() * 80);
  for (std::size_t k = 0; k < time_s.size(); ++k)
    for (std::size_t m = 0; m < markers.size(); ++m) {
      const Eigen::Vector3d x = markers[m].marker.position_mm + d[k][m];
      s += fmt::format("{:.6g},{},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g}\n", time_s[k],
                       markers[m].marker.id, x.x(), x.y(), x.z(), d[k][m].x(), d[k][m].y(), d[k][m].z());
    }
  pipeline::write_text_atomic(path, s);
}

void write_force_csv(const std::filesystem::path& path, const std::vector<StepRecord>& steps, int actor) {
  std::string s =
      "time_s,guide_depth_mm,contact_force_mN,contact_force_along_travel_mN,active_contacts,"
      "max_penetration_mm,gs_iterations,gs_residual_mm,gs_converged\n";
  for (const auto& r : steps) {
    auto value = [&](const char* name) {
      if (actor < 0 || actor >= static_cast<int>(r.actor_values.size())) return 0.0;
      for (const auto& [key, v] : r.actor_values[actor])
        if (key == name) return v;
      return 0.0;
    };
    s += fmt::format("{:.6g},{:.9g},{:.9g},{:.9g},{},{:.6g},{},{:.3e},{}\n", r.time_s, value("guide_depth_mm"),
                     value("contact_force_mN"), value("contact_force_along_travel_mN"),
                     static_cast<int>(value("active_contacts")), value("max_penetration_mm"),
                     r.gauss_seidel.iterations, r.gauss_seidel.residual, r.gauss_seidel.converged ? 1 : 0);
  }
  pipeline::write_text_atomic(path, s);
}

void write_tip_csv(const std::filesystem::path& path, const std::vector<NeedleStepValues>& trajectory) {
  std::string tip = "time_s,depth_mm,x_mm,y_mm,z_mm,rows,max_residual_mm,sum_abs_lambda_mN,shaft_friction_mN\n";
  for (const NeedleStepValues& v : trajectory)
    tip += fmt::format("{:.6f},{:.9g},{:.9g},{:.9g},{:.9g},{},{:.3e},{:.6g},{:.6g}\n", v.time_s, v.depth_mm,
                       v.tip_mm.x(), v.tip_mm.y(), v.tip_mm.z(), v.rows, v.max_residual_mm, v.sum_abs_lambda_mN,
                       v.friction_mN);
  pipeline::write_text_atomic(path, tip);
}

void write_needle_csv(const std::filesystem::path& path, const std::vector<double>& time_s,
                      const std::vector<std::vector<Eigen::Vector3d>>& shapes) {
  std::string shape = "time_s,node,x_mm,y_mm,z_mm\n";
  for (std::size_t k = 0; k < shapes.size(); ++k)
    for (std::size_t i = 0; i < shapes[k].size(); ++i)
      shape += fmt::format("{:.6f},{},{:.9g},{:.9g},{:.9g}\n", time_s[k], i, shapes[k][i].x(), shapes[k][i].y(),
                           shapes[k][i].z());
  pipeline::write_text_atomic(path, shape);
}

void print_run_summary(const nlohmann::json& summary, int steps) {
  const auto& t = summary["timings"];
  std::cout << fmt::format(
      "{} steps in {:.3f} s ({:.0f} steps/s; per step {:.3f} ms solve + {:.3f} ms constraints); "
      "wall {:.3f} s, peak {:.0f} MiB\n",
      steps, t["stepping_s"].get<double>(), t["steps_per_s"].get<double>(),
      t["per_step_solve_ms"].get<double>(), t["per_step_constraint_ms"].get<double>(),
      t["wall_s"].get<double>(), t["peak_memory_mib"].get<double>());
  if (summary.contains("guide")) {
    const auto& g = summary["guide"];
    std::cout << fmt::format("guide: depth {:.3f} mm, force {:.2f} mN, {} contacts, max penetration {:.2e} mm\n",
                             g["final_depth_mm"].get<double>(), g["final_contact_force_mN"].get<double>(),
                             g["final_active_contacts"].get<int>(), g["max_penetration_mm"].get<double>());
  }
  if (summary.contains("needle")) {
    const auto& n = summary["needle"];
    const auto& tip = n["final_tip_mm"];
    std::cout << fmt::format("needle: depth {:.2f} mm, tip ({:.3f}, {:.3f}, {:.3f}) mm, worst constraint residual "
                             "{:.2e} mm, peak sum |lambda| {:.1f} mN; wrote tip.csv, needle.csv\n",
                             n["final_depth_mm"].get<double>(), tip[0].get<double>(), tip[1].get<double>(),
                             tip[2].get<double>(), n["worst_constraint_residual_mm"].get<double>(),
                             n["peak_sum_abs_lambda_mN"].get<double>());
  }
  for (const auto& m : summary["final_markers"])
    std::cout << fmt::format("marker {}: |d| = {:.4f} mm\n", m["marker"].get<int>(), m["magnitude_mm"].get<double>());
  for (const auto& w : summary["warnings"]) std::cerr << "warning: " << w.get<std::string>() << "\n";
}

}  // namespace prostasim::scenario
