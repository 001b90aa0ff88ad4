#include "prostasim/meshing/mesh_criteria.hpp"

#include <cmath>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::meshing {

nlohmann::json to_json(const MeshCriteria& c) {
  return {{"facet_size_mm", c.facet_size_mm},
          {"facet_distance_mm", c.facet_distance_mm},
          {"facet_angle_deg", c.facet_angle_deg},
          {"cell_radius_edge_ratio", c.cell_radius_edge_ratio},
          {"cell_size_mm", c.cell_size_mm},
          {"label_smoothing_sigma_mm", c.label_smoothing_sigma_mm},
          {"thin_organ_distance_factor", c.thin_organ_distance_factor},
          {"target_tet_count", c.target_tet_count},
          {"target_tolerance", c.target_tolerance}};
}

nlohmann::json to_json(const MeshOptimisation& o) {
  return {{"lloyd", o.lloyd},
          {"odt", o.odt},
          {"smoothing_iterations", o.smoothing_iterations},
          {"perturb", o.perturb},
          {"exude", o.exude},
          {"sliver_bound_deg", o.sliver_bound_deg},
          {"rounds", o.rounds},
          {"perturb_random_tries", o.perturb_random_tries},
          {"perturb_attempts_per_vertex", o.perturb_attempts_per_vertex},
          {"min_dihedral_deg", o.min_dihedral_deg},
          {"final_passes", o.final_passes},
          {"final_pass_random_tries", o.final_pass_random_tries},
          {"sliver_refinements", o.sliver_refinements}};
}

void validate(const MeshSettings& settings) {
  const MeshCriteria& c = settings.criteria;
  auto require = [](bool ok, const std::string& message) {
    PROSTASIM_CHECK(ok, pipeline::UsageError, message);
  };
  require(std::isfinite(c.facet_size_mm) && c.facet_size_mm >= 0,
          fmt::format("facet_size_mm must be >= 0, 0 = chosen from the input (got {})",
                      c.facet_size_mm));
  require(std::isfinite(c.facet_distance_mm) && c.facet_distance_mm >= 0,
          fmt::format("facet_distance_mm must be >= 0, 0 = chosen from the input (got {})",
                      c.facet_distance_mm));
  require(c.facet_angle_deg > 0 && c.facet_angle_deg <= 30,
          fmt::format("facet_angle_deg must be in (0, 30], where CGAL is guaranteed to terminate "
                      "(got {})", c.facet_angle_deg));
  require(c.cell_radius_edge_ratio >= 2,
          fmt::format("cell_radius_edge_ratio must be >= 2, where CGAL is guaranteed to terminate "
                      "(got {})", c.cell_radius_edge_ratio));
  require(std::isfinite(c.cell_size_mm),
          fmt::format("cell_size_mm must be a number (got {})", c.cell_size_mm));
  require(c.label_smoothing_sigma_mm >= 0 && c.label_smoothing_sigma_mm <= 10,
          fmt::format("label_smoothing_sigma_mm must be in [0, 10] (got {})",
                      c.label_smoothing_sigma_mm));
  require(c.thin_organ_distance_factor >= 0 && c.thin_organ_distance_factor <= 10,
          fmt::format("thin_organ_distance_factor must be in [0, 10] (got {})",
                      c.thin_organ_distance_factor));
  if (c.cell_size_mm <= 0) {
    require(c.target_tet_count >= 100 && c.target_tet_count <= 3000000,
            fmt::format("target_tet_count must be in [100, 3000000] (got {})", c.target_tet_count));
    require(c.target_tolerance > 0 && c.target_tolerance < 1,
            fmt::format("target_tolerance must be in (0, 1) (got {})", c.target_tolerance));
  }
  const MeshOptimisation& o = settings.optimisation;
  require(o.sliver_bound_deg >= 0 && o.sliver_bound_deg < 70,
          fmt::format("sliver_bound_deg must be in [0, 70) (got {})", o.sliver_bound_deg));
  require(o.perturb_random_tries >= 0 && o.perturb_random_tries <= 1000,
          fmt::format("perturb_random_tries must be in [0, 1000] (got {})",
                      o.perturb_random_tries));
  require(std::isfinite(o.perturb_attempts_per_vertex) && o.perturb_attempts_per_vertex > 0 &&
              o.perturb_attempts_per_vertex <= 1e6,
          fmt::format("perturb_attempts_per_vertex must be in (0, 1e6] (got {})",
                      o.perturb_attempts_per_vertex));
  require(o.min_dihedral_deg >= 0 && o.min_dihedral_deg < 70,
          fmt::format("min_dihedral_deg must be in [0, 70) (got {})", o.min_dihedral_deg));
  require(o.final_passes >= 0 && o.final_passes <= 10,
          fmt::format("final_passes must be in [0, 10] (got {})", o.final_passes));
  require(o.final_pass_random_tries >= 0 && o.final_pass_random_tries <= 1000,
          fmt::format("final_pass_random_tries must be in [0, 1000] (got {})", o.final_pass_random_tries));
  require(o.sliver_refinements >= 0 && o.sliver_refinements <= 10,
          fmt::format("sliver_refinements must be in [0, 10] (got {})", o.sliver_refinements));
  require(o.rounds >= 1 && o.rounds <= 10,
          fmt::format("optimisation rounds must be in [1, 10] (got {})", o.rounds));
  require(o.smoothing_iterations >= 1 && o.smoothing_iterations <= 1000,
          fmt::format("smoothing_iterations must be in [1, 1000] (got {})",
                      o.smoothing_iterations));
  require(settings.max_size_trials >= 2 && settings.max_size_trials <= 30,
          fmt::format("max_size_trials must be in [2, 30] (got {})", settings.max_size_trials));
}

}  // namespace prostasim::meshing
