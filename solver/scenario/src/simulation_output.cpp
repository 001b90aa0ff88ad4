#include "prostasim/scenario/simulation_output.hpp"

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::scenario {

void write_markers_csv(const std::filesystem::path& path, const std::vector<double>& time_s,
                       const std::vector<contact::EmbeddedMarker>& markers,
                       const std::vector<std::vector<Eigen::Vector3d>>& d) {
  PROSTASIM_CHECK(time_s.size() == d.size(), InternalError, "marker samples and times differ");
  std::string s = "time_s,marker,x_mm,y_mm,z_mm,dx_mm,dy_mm,dz_mm\n";
  s.reserve(time_s.size() * markers.size() * 80);
  for (std::size_t k = 0; k < time_s.size(); ++k)
    for (std::size_t m = 0; m < markers.size(); ++m) {
      const Eigen::Vector3d x = markers[m].marker.position_mm + d[k][m];
      s += fmt::format("{:.6g},{},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g}\n", time_s[k],
                       markers[m].marker.id, x.x(), x.y(), x.z(), d[k][m].x(), d[k][m].y(), d[k][m].z());
    }
  write_text_atomic(path, s);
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
  write_text_atomic(path, s);
}

}  // namespace prostasim::scenario
