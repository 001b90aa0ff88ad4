#pragma once
// The settings of the multi-material volume mesher, in one place with named fields and units.
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

namespace prostasim {

// Sizes are in world millimetres (the mesher works in the scaled voxel frame, where a millimetre
// is a millimetre). CGAL's meanings: facet_size_mm bounds the radius of the surface Delaunay balls,
// facet_distance_mm the distance between a facet and the organ boundary, cell_size_mm the
// circumradius of the tetrahedra.
struct MeshCriteria {
  double facet_size_mm = 4.5;
  // Why 1.0 with the thin-organ rule below: a uniform 1.0 lost 3.4% of the prostate and 4.9% of
  // the pubic bone on the default phantom (chords of convex boundaries); a uniform 0.7 still
  // lost 3.2% of the pubic bone, and tightening every organ leaves too many surface facets for
  // 35,000 tetrahedra. Radius-edge 2 (instead of CGAL's usual 3) leaves the perturber fewer
  // slivers (see docs/benchmarks/meshing.md).
  double facet_distance_mm = 1.0;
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
  double sliver_bound_deg = 14.0;  // perturb/exude aim to lift every dihedral angle above this
  int rounds = 2;                  // perturb + exude passes
};

struct MeshSettings {
  MeshCriteria criteria;
  MeshOptimisation optimisation;
  unsigned seed = 1;  // CGAL's random generator (initial points, perturbation)
  // Cheap unoptimised trial meshes allowed when choosing the cell size.
  int max_size_trials = 8;
};

nlohmann::json to_json(const MeshCriteria& criteria);
nlohmann::json to_json(const MeshOptimisation& optimisation);

// UsageError naming the setting when a value is out of range (sizes <= 0, angle > 30, ...).
void validate(const MeshSettings& settings);

}  // namespace prostasim
