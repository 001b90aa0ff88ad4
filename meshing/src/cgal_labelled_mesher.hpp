#pragma once
// Private plain interface to CGAL Mesh_3 on a labelled voxel array (the only Mesh_3 translation
// unit is cgal_labelled_mesher.cpp: it costs ~45 s and ~3 GB to compile).
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "prostasim/meshing/mesh_criteria.hpp"

namespace prostasim::meshing::detail {

struct LabelledVoxels {
  std::array<std::int64_t, 3> dims{0, 0, 0};
  std::array<double, 3> spacing_mm{1, 1, 1};
  std::vector<std::uint8_t> labels;  // x fastest; 0 = outside the domain
};

struct CgalRunParameters {
  double facet_size_mm = 4.5;
  double facet_distance_mm = 1.0;
  double facet_angle_deg = 30.0;
  double cell_radius_edge_ratio = 3.0;
  double cell_size_mm = 0.0;  // <= 0: no cell size bound
  double label_smoothing_sigma_mm = 0.0;  // > 0: weighted labelled domain (smooth boundaries)
  // Per subdomain (label value): a tighter facet distance for the patches it bounds; 0 = global.
  std::array<double, 256> organ_facet_distance_mm{};
  // Per subdomain: its own facet size (0 = global); a patch between two organs takes the
  // geometric mean of theirs (the surface stage sizes each organ's triangles to one mean edge).
  std::array<double, 256> organ_facet_size_mm{};
  // Protect the curves where three or more labels meet (junction_curves.hpp) with CGAL's
  // protecting balls, spaced at most the facet size apart.
  bool protect_junctions = false;
  double junction_min_length_mm = 2.0;  // shorter curve pieces are merged or dropped
  bool optimise = true;
  MeshOptimisation optimisation;
  // Called with a line before each long CGAL step (may be empty).
  std::function<void(const std::string&)> progress;
  unsigned seed = 1;
};

// A boundary facet of the complex: vertices v, the vertex of the cell on the `inside` side that is
// not on the facet (to orient it), the subdomains on either side (0 = outside), and the surface
// patch index CGAL stored (its pair of subdomains, kept to check it agrees).
struct RawFacet {
  std::array<int, 3> v{};
  int opposite = -1;
  int inside = 0;
  int outside = 0;
  std::array<int, 2> patch{0, 0};
};

// One refinement of the triangulation: to `cell_size_mm` (0 = no cell size bound), giving `cells`.
struct RefineStep {
  double cell_size_mm = 0;
  long long cells = 0;
  double seconds = 0;
};

// One perturb + exude round of the optimiser.
struct OptimisationRound {
  double perturb_bound_reached_deg = 0;  // the last sliver bound the perturber reached
  long long perturb_attempts = 0;        // perturbation attempts (a Li random try counts 1 each)
  double min_dihedral_deg = 0;           // of the complex after the round's exudation
  double perturb_seconds = 0, exude_seconds = 0;
  bool final_pass = false;  // a one-step pass at the documented minimum (after the rounds)
  // > 0: the round follows a local refinement around this many tetrahedra below the minimum,
  // which added `refined_points` vertices.
  int refined_slivers = 0;
  long long refined_points = 0;
};

struct RawComplex {
  // Scaled voxel frame: voxel centre (i, j, k) sits at (i*sx, j*sy, k*sz).
  std::vector<std::array<double, 3>> points;
  std::vector<std::array<int, 4>> cells;  // positively oriented in the scaled voxel frame
  std::vector<int> cell_subdomain;
  std::vector<RawFacet> facets;
  double refine_seconds = 0, lloyd_seconds = 0, odt_seconds = 0, perturb_seconds = 0,
         exude_seconds = 0;
  std::vector<RefineStep> refine_steps;
  std::vector<OptimisationRound> rounds;
  bool stopped_before_optimisation = false;  // next_cell_size asked to stop (returned < 0)
};

// After each refinement: the cell count so far -> the next, smaller cell size to refine the same
// triangulation to (> 0), 0 to go on to the optimisers, < 0 to stop (no optimisation, no output
// cells needed: the caller will mesh again with other criteria).
using NextCellSize = std::function<double(long long cells)>;

// Pads the image with one voxel of label 0 (so an organ touching the image border ends half a
// voxel outside it, like its voxels do), initialises the triangulation from the labelled image
// (every connected component gets seed points, so small organs are not missed), refines, and
// optimises when asked. Deterministic for a given seed: CGAL's generators are seeded and the
// optimisers are bounded by counts (rounds, attempts), never by time.
// Weights for CGAL's weighted labelled-image domain (one uint8 per voxel, same layout).
std::vector<std::uint8_t> label_weights(const std::vector<std::uint8_t>& labels,
                                        const std::array<std::int64_t, 3>& dims,
                                        const std::array<double, 3>& spacing_mm, double sigma_mm);

// With `next_cell_size` the triangulation is refined again, incrementally, to each cell size it
// returns (refinement only adds points, so a coarse first pass is never wasted).
RawComplex mesh_labelled_voxels(const LabelledVoxels& image, const CgalRunParameters& parameters,
                                const NextCellSize& next_cell_size = {});

}  // namespace prostasim::meshing::detail
