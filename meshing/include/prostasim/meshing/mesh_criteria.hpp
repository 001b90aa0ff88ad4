#pragma once
// The settings of the multi-material volume mesher, in one place with named fields and units.
#include <cstdint>
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

namespace prostasim::meshing {

// Sizes are in world millimetres (the mesher works in the scaled voxel frame, where a millimetre
// is a millimetre). CGAL's meanings: facet_size_mm bounds the radius of the surface Delaunay balls,
// facet_distance_mm the distance between a facet and the organ boundary, cell_size_mm the
// circumradius of the tetrahedra.
struct MeshCriteria {
  // <= 0: chosen from the input (4.5 mm, the study's, coarsened when the facet criteria alone
  // would exceed target_tet_count; see mesh_label_image).
  double facet_size_mm = 0.0;
  // Why 1.0 with the thin-organ rule below: a uniform 1.0 lost 3.4% of the prostate and 4.9% of
  // the pubic bone on the default phantom (chords of convex boundaries); a uniform 0.7 still
  // lost 3.2% of the pubic bone, and tightening every organ leaves too many surface facets for
  // 35,000 tetrahedra. Radius-edge 2 (instead of CGAL's usual 3) leaves the perturber fewer
  // slivers (see docs/benchmarks/meshing.md).
  // <= 0: chosen from the input: max(1.0 mm, half the largest voxel spacing), coarsened with the
  // facet size (a facet distance below the voxel staircase makes the surface follow every step).
  double facet_distance_mm = 0.0;
  double facet_angle_deg = 30.0;        // CGAL guarantees termination only up to 30
  double cell_radius_edge_ratio = 2.0;  // and only from 2 up
  // <= 0: chosen by the mesher so the mesh has target_tet_count tetrahedra (within tolerance).
  double cell_size_mm = 0.0;
  // > 0: organs thinner than others get a tighter facet distance on their boundary:
  // min(facet_distance_mm, factor x volume / voxel-surface area), floored at half of
  // facet_distance_mm. Thin organs (a pubic bone, a rectal wall) otherwise lose volume to the
  // chords first: on the default phantom the pubic bone lost 3.2% at 0.7 mm.
  double thin_organ_distance_factor = 0.18;
  // > 0: organ boundaries follow Gaussian-smoothed label indicators (CGAL's weighted labelled
  // domain) instead of the voxel staircase; 0: plain labelled image.
  double label_smoothing_sigma_mm = 0.0;
  std::int64_t target_tet_count = 35000;
  double target_tolerance = 0.10;  // relative
};

// Mesh improvement after refinement. Time limits would make the result depend on the machine's
// speed, so the optimisers are bounded by iteration counts and a sliver bound instead.
struct MeshOptimisation {
  bool lloyd = false;
  bool odt = false;
  int smoothing_iterations = 20;  // for lloyd / odt
  bool perturb = true;
  bool exude = true;
  // Perturb/exude aim to lift every dihedral angle above this. Why the documented minimum and not
  // 1 degree above it: CGAL's perturber raises its bound 1 degree at a time and the last step
  // costs the most; 13 took 8.6 s of CPU on the phantom, 12 took 5.5 s and still met 12.00
  // (docs/benchmarks/meshing.md).
  double sliver_bound_deg = 12.0;
  // Perturb + exude passes at most; they stop earlier once a pass gains nothing or the bound is
  // met (see docs/benchmarks/meshing.md for the trials behind these three numbers).
  int rounds = 4;
  // Tries of CGAL's random perturbation per vertex (the last resort after the gradient moves;
  // CGAL's own default is 100): 50 reached the same minimum at a third of the time.
  int perturb_random_tries = 50;
  // Work bound of one perturbation pass: attempts per mesh vertex (a random try counts one).
  // A count, not a clock, so the mesh is the same on any machine; on the phantom a pass needs
  // about 10.
  double perturb_attempts_per_vertex = 40.0;
  // The minimum dihedral angle the mesh is documented to reach: tetrahedra below it are listed
  // (organ and place) in the result, and the stage reports them.
  double min_dihedral_deg = 12.0;
  // Passes after the rounds while tetrahedra stay below min_dihedral_deg: one perturbation step
  // straight at min_dihedral_deg (only those tetrahedra's vertices are tried, each with
  // final_pass_random_tries random tries; a stubborn vertex no longer ends the pass) and an
  // exudation. They stop once the minimum holds or a pass gains nothing; on a mesh that meets the
  // minimum after the rounds they cost nothing.
  int final_passes = 3;
  int final_pass_random_tries = 200;
  // Local refinements while tetrahedra stay below min_dihedral_deg after the rounds and final
  // passes: the triangulation is refined again only around them (cells and surface facets within
  // half a longest edge of each to 0.4 of it), then the rounds and final passes run once more. Why:
  // the perturber and the exuder may not change the surface facets, so a flat tetrahedron whose
  // vertices all lie on an organ boundary (or one whose four faces all are boundary, a
  // one-tetrahedron island) stays whatever they try; refining the surface there replaces it.
  // On a mesh that meets the minimum before, they cost nothing.
  int sliver_refinements = 3;
};

struct MeshSettings {
  MeshCriteria criteria;
  MeshOptimisation optimisation;
  unsigned seed = 1;  // CGAL's random generator (initial points, perturbation)
  // Meshes allowed when choosing the facet criteria and the cell size (each may refine
  // several times).
  int max_size_trials = 8;
  // Called with a line of progress after each refinement and optimisation round (may be empty).
  std::function<void(const std::string&)> progress;
};

nlohmann::json to_json(const MeshCriteria& criteria);
nlohmann::json to_json(const MeshOptimisation& optimisation);

// UsageError naming the setting when a value is out of range (sizes <= 0, angle > 30, ...).
void validate(const MeshSettings& settings);

}  // namespace prostasim::meshing
