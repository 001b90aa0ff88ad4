#include "prostasim/meshing/mesh_report.hpp"

#include <fmt/format.h>

namespace prostasim::meshing {

nlohmann::json mesh_quality_report(const std::string& input, const MeshSettings& settings,
                                   const VolumeMeshResult& result, const MeshQuality& quality,
                                   const NodeSets& node_sets, const MeshRunFigures& run) {
  nlohmann::json report = to_json(quality);
  report["input"] = input;
  report["criteria"] = to_json(settings.criteria);
  report["criteria"]["cell_size_mm_used"] = result.cell_size_mm;
  report["criteria"]["facet_size_mm_used"] = result.facet_size_mm_used;
  report["criteria"]["facet_distance_mm_used"] = result.facet_distance_mm_used;
  report["slivers_below_min_dihedral"] = to_json(result.slivers);
  report["optimisation"] = to_json(settings.optimisation);
  report["optimisation"]["enabled"] = run.optimise;
  report["optimisation_rounds"] = to_json(result.optimisation_rounds);
  report["seed"] = settings.seed;
  nlohmann::json trials = nlohmann::json::array();
  for (const auto& t : result.trials)
    trials.push_back({{"cell_size_mm", t.cell_size_mm}, {"tets", t.tets}, {"seconds", t.seconds}});
  report["size_trials"] = trials;
  report["cgal_patch_disagreements"] = result.patch_mismatches;
  report["time_s"] = {{"total_meshing", run.meshing_seconds}, {"size_trials", result.trial_seconds},
                      {"refine", result.refine_seconds},      {"lloyd", result.lloyd_seconds},
                      {"odt", result.odt_seconds},            {"perturb", result.perturb_seconds},
                      {"exude", result.exude_seconds}};
  report["peak_memory_mib"] = run.peak_memory_mib;
  report["simulate_peak_memory_estimate_mib"] = run.simulate_peak_memory_estimate_mib;
  nlohmann::json set_sizes = nlohmann::json::object();
  for (const auto& [name, nodes] : node_sets.sets) set_sizes[name] = nodes.size();
  report["node_set_sizes"] = set_sizes;
  report["coordinates"] = "world millimetres, RAS (NIfTI world of the label map)";
  return report;
}

std::string mesh_quality_summary(const VolumeMeshResult& result, const MeshQuality& quality,
                                 const NodeSets& node_sets, const MeshRunFigures& run) {
  std::string summary = quality_summary_text(quality);
  summary += fmt::format("cell size {:.3f} mm; meshing {:.2f} s (trials {:.2f}, refine {:.2f}, "
                         "perturb {:.2f}, exude {:.2f}); peak memory {:.0f} MiB\n",
                         result.cell_size_mm, run.meshing_seconds, result.trial_seconds,
                         result.refine_seconds, result.perturb_seconds, result.exude_seconds,
                         run.peak_memory_mib);
  summary += fmt::format("prostasim-simulate peak memory estimate: {:.0f} MiB\n",
                         run.simulate_peak_memory_estimate_mib);
  for (const auto& [name, nodes] : node_sets.sets)
    summary += fmt::format("node set {}: {} nodes\n", name, nodes.size());
  return summary;
}

}  // namespace prostasim::meshing
