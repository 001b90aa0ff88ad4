#pragma once
// The meshing options of prostasim-mesh (meshing/mesh_criteria.hpp holds the settings and their
// meanings): every criterion and optimisation setting, each also a pipeline.toml key of
// [stages.mesh.parameters] (the driver turns `thin_organ_distance_factor = 0.3` into
// `--thin-organ-distance-factor 0.3`).
#include <CLI/CLI.hpp>

#include "prostasim/meshing/mesh_criteria.hpp"

namespace prostasim::stages {

inline void add_mesh_options(CLI::App& app, meshing::MeshSettings& settings, bool& optimise) {
  meshing::MeshCriteria& c = settings.criteria;
  meshing::MeshOptimisation& o = settings.optimisation;
  app.add_option("--facet-size-mm", c.facet_size_mm, "CGAL facet size (surface ball radius); 0 = from the input");
  app.add_option("--facet-distance-mm", c.facet_distance_mm, "max facet-to-boundary distance; 0 = from the input");
  app.add_option("--facet-angle-deg", c.facet_angle_deg, "min facet angle (<= 30)");
  app.add_option("--cell-radius-edge-ratio", c.cell_radius_edge_ratio, "max radius-edge ratio");
  app.add_option("--thin-organ-distance-factor", c.thin_organ_distance_factor,
                 "thin organs' facet distance: this x volume / boundary area, within [1/2, 1] x "
                 "the facet distance; 0 = off");
  app.add_option("--label-smoothing-sigma-mm", c.label_smoothing_sigma_mm,
                 "smooth organ boundaries (Gaussian-weighted labels); 0 = voxel labels");
  app.add_option("--cell-size-mm", c.cell_size_mm,
                 "max tetrahedron circumradius; 0 = choose it to reach --target-tets");
  app.add_option("--target-tets", c.target_tet_count, "target tetrahedron count");
  app.add_option("--target-tolerance", c.target_tolerance, "relative tolerance on the count");
  app.add_flag("!--no-optimise", optimise, "skip all mesh optimisation");
  app.add_flag("--lloyd", o.lloyd, "Lloyd smoothing before perturb/exude");
  app.add_flag("--odt", o.odt, "ODT smoothing before perturb/exude");
  app.add_flag("!--no-perturb", o.perturb, "skip sliver perturbation");
  app.add_flag("!--no-exude", o.exude, "skip sliver exudation");
  app.add_option("--sliver-bound-deg", o.sliver_bound_deg, "perturb/exude dihedral target");
  app.add_option("--optimisation-rounds", o.rounds, "perturb + exude passes");
  app.add_option("--final-passes", o.final_passes, "one-step passes at the minimum dihedral if below it");
  app.add_option("--final-pass-random-tries", o.final_pass_random_tries, "random tries per vertex there");
  app.add_option("--sliver-refinements", o.sliver_refinements,
                 "local refinements around tets still below the minimum dihedral, each then optimised");
  app.add_option("--seed", settings.seed, "random seed (same input and seed, same mesh)");
}

}  // namespace prostasim::stages
