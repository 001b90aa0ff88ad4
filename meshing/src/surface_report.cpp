#include "prostasim/meshing/surface_report.hpp"

#include <cmath>

#include <fmt/format.h>

namespace prostasim::meshing {

std::string OrganSurfaceVerdict::reason_text() const {
  std::string text;
  for (std::size_t i = 0; i < reasons.size(); ++i) text += (i ? ", " : "") + reasons[i];
  return text;
}

std::vector<OrganSurfaceVerdict> judge_organ_surfaces(const SurfaceMeshResult& result,
                                                      const MeshQuality& quality,
                                                      double volume_tolerance) {
  std::vector<OrganSurfaceVerdict> out;
  for (const auto& surface : result.surfaces) {
    OrganSurfaceVerdict v;
    v.surface = &surface;
    v.check = check_surface(surface);
    v.voxel_volume_mm3 = result.complex.organ_voxel_volume_mm3.at(surface.organ_id);
    v.volume_error = (v.check.enclosed_volume_mm3 - v.voxel_volume_mm3) / v.voxel_volume_mm3;
    for (const auto& o : quality.organs)
      if (o.id == surface.organ_id) v.edges_mm = o.surface_edges_mm;
    const auto size = result.organ_facet_size_mm.find(surface.organ_id);
    v.facet_size_mm = size == result.organ_facet_size_mm.end() ? 0.0 : size->second;
    const auto distance = result.organ_facet_distance_mm.find(surface.organ_id);
    v.facet_distance_mm = distance == result.organ_facet_distance_mm.end() ? 0.0 : distance->second;
    if (surface.triangles.empty()) v.reasons.push_back("has no boundary triangles");
    if (!v.check.closed) v.reasons.push_back("is not closed");
    if (v.check.self_intersecting) v.reasons.push_back("has crossing triangles");
    if (v.check.closed && !v.check.outward_oriented) v.reasons.push_back("is not outward oriented");
    // Why only organs of 10 cm^3 and more: a small organ's chords cut a larger share of it.
    if (v.check.closed && v.voxel_volume_mm3 >= 10000 && std::abs(v.volume_error) > volume_tolerance)
      v.reasons.push_back(fmt::format(
          "encloses {:.2f} cm^3 against {:.2f} cm^3 of voxels ({:+.1f}%, allowed {:.1f}%: "
          "--volume-tolerance, pipeline.toml [stages.surface.parameters] volume_tolerance)",
          v.check.enclosed_volume_mm3 / 1000, v.voxel_volume_mm3 / 1000, v.volume_error * 100,
          volume_tolerance * 100));
    out.push_back(std::move(v));
  }
  return out;
}

std::string organ_surface_table(const std::vector<OrganSurfaceVerdict>& verdicts) {
  std::string out = fmt::format("{:<12} {:>6} {:>7} {:>8} {:>7} {:>8} {:>9} {:>9} {:>7} {:>8} {:>7}\n",
                                "organ", "closed", "manif.", "crossing", "outward", "triangl.",
                                "vol_cm3", "voxel_cm3", "err_%", "edge_mm", "status");
  for (const auto& v : verdicts)
    out += fmt::format("{:<12} {:>6} {:>7} {:>8} {:>7} {:>8} {:>9.2f} {:>9.2f} {:>7.2f} {:>8.2f} {:>7}\n",
                       v.surface->organ, v.check.closed, v.check.manifold, v.check.self_intersecting,
                       v.check.outward_oriented, v.surface->triangles.size(),
                       v.check.enclosed_volume_mm3 / 1000, v.voxel_volume_mm3 / 1000,
                       v.volume_error * 100, v.edges_mm.mean, v.ok() ? "written" : "FAILED");
  return out;
}

nlohmann::json to_json(const OrganSurfaceVerdict& v) {
  const OrganSurface& s = *v.surface;
  return {{"organ", s.organ},
          {"id", s.organ_id},
          {"written", v.ok()},
          {"failure", v.reason_text()},
          {"triangles", s.triangles.size()},
          {"vertices", s.vertices.size()},
          {"closed", v.check.closed},
          {"manifold", v.check.manifold},
          {"non_manifold_vertices_split", v.check.non_manifold_vertices},
          {"touching_face_pairs", v.check.touching_face_pairs},
          {"self_intersecting", v.check.self_intersecting},
          {"outward_oriented", v.check.outward_oriented},
          {"components", v.check.components},
          {"enclosed_volume_mm3", v.check.enclosed_volume_mm3},
          {"voxel_volume_mm3", v.voxel_volume_mm3},
          {"volume_error_relative", v.volume_error},
          {"facet_size_mm", v.facet_size_mm},
          {"facet_distance_mm", v.facet_distance_mm},
          {"edge_length_mm",
           {{"mean", v.edges_mm.mean}, {"stddev", v.edges_mm.stddev}, {"min", v.edges_mm.min},
            {"max", v.edges_mm.max}}},
          {"files", v.ok() ? nlohmann::json{s.organ + ".stl", s.organ + ".ply"} : nlohmann::json::array()}};
}

nlohmann::json surface_tries_json(const SurfaceMeshResult& result) {
  nlohmann::json tries = nlohmann::json::array();
  for (const auto& it : result.iterations) {
    nlohmann::json per_organ = nlohmann::json::object();
    for (const auto& surface : result.surfaces)
      per_organ[surface.organ] = {{"facet_size_mm", it.facet_size_mm.at(surface.organ_id)},
                                  {"facet_distance_mm", it.facet_distance_mm.count(surface.organ_id)
                                                            ? it.facet_distance_mm.at(surface.organ_id) : 0.0},
                                  {"mean_edge_mm", it.mean_edge_mm.at(surface.organ_id)}};
    tries.push_back({{"organs", per_organ},
                     {"sound_organs", it.sound_organs},
                     {"manifold_organs", it.manifold_organs},
                     {"worst_edge_error_relative", it.worst_edge_error},
                     {"wall_s", it.seconds}});
  }
  return tries;
}

}  // namespace prostasim::meshing
