// The one translation unit that instantiates CGAL Mesh_3 on a labelled image.
#include "cgal_labelled_mesher.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstring>
#include <iostream>
#include <memory>
#include <sstream>
#include <unordered_map>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Image_3.h>
#include <CGAL/Labeled_mesh_domain_3.h>
#include <CGAL/Mesh_domain_with_polyline_features_3.h>
#include <CGAL/Mesh_3/Sliver_perturber.h>
#include <CGAL/Mesh_3/dihedral_angle_3.h>
#include <CGAL/Mesh_3/initialize_triangulation_from_labeled_image.h>
#include <CGAL/Mesh_3/sliver_criteria.h>
#include <CGAL/Mesh_3/vertex_perturbation.h>
#include <CGAL/Mesh_complex_3_in_triangulation_3.h>
#include <CGAL/Mesh_criteria_3.h>
#include <CGAL/Mesh_triangulation_3.h>
#include <CGAL/Random.h>
#include <CGAL/make_mesh_3.h>
#include <CGAL/refine_mesh_3.h>
#include <fmt/format.h>

#include "junction_curves.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/heartbeat.hpp"
#include "prostasim/pipeline/stage.hpp"

namespace prostasim::meshing::detail {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using ImageDomain = CGAL::Labeled_mesh_domain_3<Kernel>;
// Why the feature domain always: with no features added it meshes exactly as the plain labelled
// domain; with the junction curves added they are protected.
using MeshDomain = CGAL::Mesh_domain_with_polyline_features_3<ImageDomain>;
using Triangulation = CGAL::Mesh_triangulation_3<MeshDomain, CGAL::Default, CGAL::Sequential_tag>::type;
using Complex = CGAL::Mesh_complex_3_in_triangulation_3<Triangulation, MeshDomain::Corner_index,
                                                        MeshDomain::Curve_index>;
using Criteria = CGAL::Mesh_criteria_3<Triangulation>;
namespace params = CGAL::parameters;

// CGAL prints progress to std::cout from inside the initialiser; keep stage output readable.
class SilenceStdout {
 public:
  SilenceStdout() : saved_(std::cout.rdbuf(sink_.rdbuf())) {}
  ~SilenceStdout() { std::cout.rdbuf(saved_); }
  // Runs `f` with std::cout restored (our own progress lines).
  template <class F>
  auto unsilenced(F&& f) {
    std::cout.rdbuf(saved_);
    struct Again {
      SilenceStdout* s;
      ~Again() { std::cout.rdbuf(s->sink_.rdbuf()); }
    } again{this};
    return f();
  }

 private:
  std::ostringstream sink_;
  std::streambuf* saved_;
};

CGAL::Image_3 make_padded_image(const LabelledVoxels& image) {
  const std::int64_t nx = image.dims[0], ny = image.dims[1], nz = image.dims[2];
  const std::int64_t px = nx + 2, py = ny + 2, pz = nz + 2;
  _image* raw = _createImage(px, py, pz, 1, image.spacing_mm[0], image.spacing_mm[1],
                             image.spacing_mm[2], 1, WK_FIXED, SGN_UNSIGNED);
  PROSTASIM_CHECK(raw != nullptr, pipeline::InternalError, "cannot allocate the CGAL image");
  // Why: the padding voxel sits at index -1 of the input, so input voxel (i,j,k) stays at
  // (i*sx, j*sy, k*sz).
  raw->tx = -image.spacing_mm[0];
  raw->ty = -image.spacing_mm[1];
  raw->tz = -image.spacing_mm[2];
  auto* data = static_cast<std::uint8_t*>(raw->data);
  std::memset(data, 0, static_cast<std::size_t>(px * py * pz));
  for (std::int64_t k = 0; k < nz; ++k)
    for (std::int64_t j = 0; j < ny; ++j)
      std::memcpy(data + 1 + px * ((j + 1) + py * (k + 1)), image.labels.data() + nx * (j + ny * k),
                  static_cast<std::size_t>(nx));
  return CGAL::Image_3(raw);
}

// Facet distance per surface patch: the tighter of the two organs' own bounds (thin organs lose
// volume to the chords of their boundary first).
struct PatchFacetDistance {
  using FT = Kernel::FT;
  using Point_3 = Kernel::Point_3;
  using Index = MeshDomain::Index;
  double global = 1.0;
  std::array<double, 256> per_organ{};
  FT operator()(const Point_3&, const int, const Index& index) const {
    if (const auto* patch = boost::get<MeshDomain::Surface_patch_index>(&index)) {
      // The tighter of the organs' own bounds; the global one when neither has its own. (The
      // thin-organ rule never sets one above the global bound, so for the volume mesher this is
      // min(global, per-organ) as before; the surface stage may set one above it.)
      double bound = std::numeric_limits<double>::max();
      for (const int organ : {patch->first, patch->second})
        if (organ > 0 && organ < 256 && per_organ[organ] > 0) bound = std::min(bound, per_organ[organ]);
      return bound == std::numeric_limits<double>::max() ? global : bound;
    }
    return global;
  }
};

// Facet size per surface patch: the geometric mean of its organs' own sizes (one organ's when the
// other side is outside or has none); the global size elsewhere.
struct PatchFacetSize {
  using FT = Kernel::FT;
  using Point_3 = Kernel::Point_3;
  using Index = MeshDomain::Index;
  double global = 4.5;
  std::array<double, 256> per_organ{};
  FT operator()(const Point_3&, const int, const Index& index) const {
    if (const auto* patch = boost::get<MeshDomain::Surface_patch_index>(&index)) {
      double log_sum = 0;
      int count = 0;
      for (const int organ : {patch->first, patch->second})
        if (organ > 0 && organ < 256 && per_organ[organ] > 0) log_sum += std::log(per_organ[organ]), ++count;
      if (count > 0) return std::exp(log_sum / count);
    }
    return global;
  }
};

// Spacing of the protecting balls along a junction curve: the smallest facet size of the surface
// patches that meet there (a patch's is the geometric mean of its organs', PatchFacetSize), from
// the labels of the eight voxels around the point; the global size where no organ has its own.
struct JunctionEdgeSize {
  using FT = Kernel::FT;
  using Point_3 = Kernel::Point_3;
  using Index = MeshDomain::Index;
  const LabelledVoxels* image = nullptr;
  double global = 4.5;
  std::array<double, 256> per_organ{};
  FT operator()(const Point_3& p, const int, const Index&) const {
    const auto& d = image->dims;
    const auto& s = image->spacing_mm;
    const std::array<double, 3> x{p.x() / s[0], p.y() / s[1], p.z() / s[2]};
    std::array<double, 8> sizes{};
    int count = 0;
    bool outside = false;
    for (int b = 0; b < 8; ++b) {
      std::array<std::int64_t, 3> v{};
      for (int a = 0; a < 3; ++a) v[a] = static_cast<std::int64_t>(std::floor(x[a])) + ((b >> a) & 1);
      const bool in = v[0] >= 0 && v[1] >= 0 && v[2] >= 0 && v[0] < d[0] && v[1] < d[1] && v[2] < d[2];
      const int label = in ? image->labels[static_cast<std::size_t>(v[0] + d[0] * (v[1] + d[1] * v[2]))] : 0;
      if (label == 0) {
        outside = true;
        continue;
      }
      const double size = per_organ[label] > 0 ? per_organ[label] : global;
      if (std::find(sizes.begin(), sizes.begin() + count, size) == sizes.begin() + count) sizes[count++] = size;
    }
    if (count == 0) return global;
    std::sort(sizes.begin(), sizes.begin() + count);
    // An organ's patch with the outside has its own size; between organs, the geometric mean.
    return outside || count == 1 ? sizes[0] : std::sqrt(sizes[0] * sizes[1]);
  }
};

using SliverCriterion = CGAL::Mesh_3::Min_dihedral_angle_criterion<Triangulation>;

// CGAL's dihedral criterion stepping its bound in one step: the perturber then works only on the
// tetrahedra below the bound and tries every one of their vertices, instead of stopping at the
// first lower bound where one vertex cannot be moved (see the final pass below).
class OneStepDihedralCriterion : public SliverCriterion {
 public:
  using SliverCriterion::SliverCriterion;
  double get_perturbation_unit() const override { return this->sliver_bound(); }
};

// Wraps one of CGAL's perturbations and charges each attempt (`cost`: the random tries it may
// make) to a shared budget; once spent, every attempt fails at once, so the perturber ends its
// current bound step quickly. A count, not a clock: the mesh stays the same on any machine.
template <class Criterion>
class BudgetedPerturbation : public CGAL::Mesh_3::Abstract_perturbation<Complex, MeshDomain, Criterion> {
  using Perturbation = CGAL::Mesh_3::Abstract_perturbation<Complex, MeshDomain, Criterion>;
  using Vertex_handle = Triangulation::Vertex_handle;
  using Cell_handle = Triangulation::Cell_handle;
  using FT = Kernel::FT;

 public:
  BudgetedPerturbation(std::unique_ptr<Perturbation> inner, long long cost, long long* budget,
                       long long* attempts)
      : inner_(std::move(inner)), cost_(cost), budget_(budget), attempts_(attempts) {}

 protected:
  std::pair<bool, Vertex_handle> do_perturb(const Vertex_handle& v,
                                            const std::vector<Cell_handle>& slivers,
                                            Complex& c3t3, const MeshDomain& domain,
                                            const Criterion& criterion,
                                            const FT& sliver_bound,
                                            std::vector<Vertex_handle>& modified_vertices,
                                            bool* could_lock_zone) const override {
    if (*budget_ < cost_) return {false, v};
    *budget_ -= cost_;
    *attempts_ += cost_;
    return (*inner_)(v, slivers, c3t3, domain, criterion, sliver_bound, modified_vertices,
                     could_lock_zone);
  }

 private:
  std::unique_ptr<Perturbation> inner_;
  long long cost_;
  long long* budget_;
  long long* attempts_;
};

// Records the last sliver bound the perturber reached.
struct BoundVisitor {
  double* reached = nullptr;
  void bound_reached(double bound) { *reached = bound; }
  void end_of_perturbation_iteration(std::size_t) {}
};

// CGAL's default perturbation sequence (as perturb_mesh_3 builds it), with the random
// perturbation's tries as a setting, all under one attempt budget, to `bound_deg`.
template <class Criterion>
double perturb_within_budget(Complex& c3t3, const MeshDomain& domain, const MeshOptimisation& o,
                             double bound_deg, int random_tries, long long* attempts) {
  using namespace CGAL::Mesh_3;
  const Criterion criterion(bound_deg, c3t3.triangulation());
  Sliver_perturber<Complex, MeshDomain, Criterion, BoundVisitor> perturber(c3t3, domain, criterion);
  long long budget = static_cast<long long>(
      o.perturb_attempts_per_vertex * double(c3t3.triangulation().number_of_vertices()));
  using Perturbation = Abstract_perturbation<Complex, MeshDomain, Criterion>;
  // The perturber owns (and deletes) what it is given.
  auto add = [&](Perturbation* inner, long long cost) {
    perturber.add_perturbation(new BudgetedPerturbation<Criterion>(std::unique_ptr<Perturbation>(inner),
                                                                   cost, &budget, attempts));
  };
  add(new Sq_radius_perturbation<Complex, MeshDomain, Criterion>(40, 0.05), 1);
  add(new Volume_perturbation<Complex, MeshDomain, Criterion>(40, 0.05), 1);
  add(new Dihedral_angle_perturbation<Complex, MeshDomain, Criterion>(40, 0.05), 1);
  if (random_tries > 0)
    add(new Li_random_perturbation<Complex, MeshDomain, Criterion>(static_cast<unsigned>(random_tries), 0.15),
        random_tries);
  double reached = 0;
  BoundVisitor visitor;
  visitor.reached = &reached;
  perturber.set_time_limit(0);
  perturber(visitor);
  return reached;
}

double cell_min_dihedral_deg(const Triangulation& triangulation, Triangulation::Cell_handle cell) {
  Kernel::Point_3 v[4];
  for (int i = 0; i < 4; ++i) v[i] = triangulation.point(cell->vertex(i)).point();
  // The dihedral angle at edge (a, b) between the faces through c and through d.
  static constexpr int kEdges[6][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2},
                                       {1, 2, 0, 3}, {1, 3, 0, 2}, {2, 3, 0, 1}};
  double lowest = 180;
  for (const auto& e : kEdges)
    lowest = std::min(lowest, std::abs(CGAL::to_double(CGAL::Mesh_3::dihedral_angle(
                                  v[e[0]], v[e[1]], v[e[2]], v[e[3]]))));
  return lowest;
}

double min_dihedral_deg(const Complex& c3t3) {
  double lowest = 180;
  for (auto cit = c3t3.cells_in_complex_begin(); cit != c3t3.cells_in_complex_end(); ++cit)
    lowest = std::min(lowest, cell_min_dihedral_deg(c3t3.triangulation(), cit));
  return lowest;
}

// Sizing fields that ask for refinement only around the given tetrahedra: within half a longest
// edge of each one's centroid, cells and surface facets to 0.4 of that edge (a tetrahedron's
// circumradius is at least half its longest edge, so each of them is refined itself), with the
// facet distance in use; elsewhere no bound at all, so the rest of the mesh stays as it is.
struct LocalRefinement {
  using FT = Kernel::FT;
  using Point_3 = Kernel::Point_3;
  using Index = MeshDomain::Index;
  static constexpr double kNone = 1e30;
  std::vector<Point_3> centres;
  std::vector<double> radius2, size;
  const PatchFacetDistance* distance = nullptr;

  double size_at(const Point_3& p) const {
    double s = kNone;
    for (std::size_t i = 0; i < centres.size(); ++i)
      if (CGAL::squared_distance(p, centres[i]) < radius2[i]) s = std::min(s, size[i]);
    return s;
  }
  struct Size {
    const LocalRefinement* local;
    FT operator()(const Point_3& p, const int, const Index&) const { return local->size_at(p); }
  };
  struct Distance {
    const LocalRefinement* local;
    FT operator()(const Point_3& p, const int dimension, const Index& index) const {
      return local->size_at(p) < kNone ? (*local->distance)(p, dimension, index) : kNone;
    }
  };
  Size size_field() const { return {this}; }
  Distance distance_field() const { return {this}; }
};

LocalRefinement around_slivers(const Complex& c3t3, double bound_deg, const PatchFacetDistance& distance) {
  LocalRefinement local;
  local.distance = &distance;
  const Triangulation& triangulation = c3t3.triangulation();
  for (auto cit = c3t3.cells_in_complex_begin(); cit != c3t3.cells_in_complex_end(); ++cit) {
    if (cell_min_dihedral_deg(triangulation, cit) >= bound_deg) continue;
    std::array<Kernel::Point_3, 4> v;
    for (int i = 0; i < 4; ++i) v[i] = triangulation.point(cit->vertex(i)).point();
    double longest2 = 0;
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j) longest2 = std::max(longest2, CGAL::squared_distance(v[i], v[j]));
    local.centres.push_back(CGAL::centroid(v[0], v[1], v[2], v[3]));
    local.radius2.push_back(0.25 * longest2);
    local.size.push_back(0.4 * std::sqrt(longest2));
  }
  return local;
}

}  // namespace

RawComplex mesh_labelled_voxels(const LabelledVoxels& image, const CgalRunParameters& p,
                                const NextCellSize& next_cell_size) {
  CGAL::get_default_random() = CGAL::Random(p.seed);
  CGAL::Random domain_random(p.seed + 1);
  const CGAL::Image_3 cgal_image = make_padded_image(image);
  CGAL::Image_3 weights;
  if (p.label_smoothing_sigma_mm > 0) {
    const std::array<std::int64_t, 3> padded{image.dims[0] + 2, image.dims[1] + 2, image.dims[2] + 2};
    const auto* labels = static_cast<const std::uint8_t*>(cgal_image.data());
    const std::vector<std::uint8_t> w =
        label_weights(std::vector<std::uint8_t>(labels, labels + cgal_image.size()), padded,
                      image.spacing_mm, p.label_smoothing_sigma_mm);
    _image* raw = _createImage(padded[0], padded[1], padded[2], 1, image.spacing_mm[0],
                               image.spacing_mm[1], image.spacing_mm[2], 1, WK_FIXED, SGN_UNSIGNED);
    PROSTASIM_CHECK(raw != nullptr, pipeline::InternalError, "cannot allocate the CGAL weights image");
    raw->tx = cgal_image.image()->tx;
    raw->ty = cgal_image.image()->ty;
    raw->tz = cgal_image.image()->tz;
    std::memcpy(raw->data, w.data(), w.size());
    weights = CGAL::Image_3(raw);
  }
  MeshDomain domain =
      p.label_smoothing_sigma_mm > 0
          ? ImageDomain::create_labeled_image_mesh_domain(cgal_image, params::weights = weights,
                                                          params::relative_error_bound = 1e-6,
                                                          params::p_rng = &domain_random)
          : ImageDomain::create_labeled_image_mesh_domain(cgal_image,
                                                          params::p_rng = &domain_random);
  RawComplex out;
  if (p.protect_junctions) {
    std::vector<std::vector<Kernel::Point_3>> curves;
    for (const auto& polyline : junction_polylines(image, p.junction_min_length_mm)) {
      curves.emplace_back();
      for (const auto& x : polyline) curves.back().emplace_back(x[0], x[1], x[2]);
    }
    domain.add_features(curves.begin(), curves.end());
  }

  double cell_size = p.cell_size_mm > 0 ? p.cell_size_mm : 0.0;
  PatchFacetDistance distance;
  distance.global = p.facet_distance_mm;
  distance.per_organ = p.organ_facet_distance_mm;
  PatchFacetSize size;
  size.global = p.facet_size_mm;
  size.per_organ = p.organ_facet_size_mm;
  JunctionEdgeSize edge_size;
  edge_size.image = &image;
  edge_size.global = p.facet_size_mm;
  edge_size.per_organ = p.organ_facet_size_mm;
  const bool sized_per_organ = std::any_of(p.organ_facet_size_mm.begin(), p.organ_facet_size_mm.end(),
                                           [](double v) { return v > 0; });
  // A constant size when no organ has its own: CGAL's scalar criterion is what the volume mesher
  // has always used (same meshes, same bytes).
  const Criteria criteria = sized_per_organ
      ? Criteria(params::edge_size = edge_size, params::facet_angle = p.facet_angle_deg,
                 params::facet_size = size,
                 params::facet_distance = distance,
                 params::cell_radius_edge_ratio = p.cell_radius_edge_ratio,
                 params::cell_size = cell_size)
      : Criteria(params::edge_size = edge_size, params::facet_angle = p.facet_angle_deg,
                          params::facet_size = p.facet_size_mm,
                          params::facet_distance = distance,
                          params::cell_radius_edge_ratio = p.cell_radius_edge_ratio,
                          params::cell_size = cell_size);

  Complex c3t3;
  {
    SilenceStdout quiet;
    // CGAL's refinement, perturbation and exudation report nothing themselves (the first facet-
    // only mesh of the 3D Slicer thorax, 276k tetrahedra, took tens of seconds): a line after each
    // 5 s without one.
    const pipeline::Heartbeat heartbeat(p.progress, [](double seconds) {
      return fmt::format("  meshing: CGAL at work, {:.0f} s so far", seconds);
    });
    pipeline::Stopwatch watch;
    initialize_triangulation_from_labeled_image(c3t3, domain, cgal_image, criteria,
                                                static_cast<unsigned char>(0),
                                                p.protect_junctions);
    // Why no reset with protection: a reset drops the weights of the protecting balls and the
    // curve edges (CGAL: "corners and edges are not restored").
    if (p.protect_junctions)
      CGAL::refine_mesh_3(c3t3, domain, criteria, params::no_perturb(), params::no_exude(),
                          params::no_lloyd(), params::no_odt(), params::no_reset_c3t3());
    else
      CGAL::refine_mesh_3(c3t3, domain, criteria, params::no_perturb(), params::no_exude(),
                          params::no_lloyd(), params::no_odt());
    out.refine_steps.push_back(
        {cell_size, static_cast<long long>(c3t3.number_of_cells_in_complex()), watch.seconds()});
    out.refine_seconds = watch.seconds();
    const auto ask = [&] {
      return quiet.unsilenced([&] { return next_cell_size(out.refine_steps.back().cells); });
    };
    double next = next_cell_size ? ask() : 0.0;
    while (next > 0) {
      // Why only ever smaller: refinement adds points; a larger bound would change nothing.
      PROSTASIM_CHECK(cell_size <= 0 || next < cell_size, pipeline::InternalError,
                      "the cell size of an incremental refinement must decrease");
      watch.reset();
      cell_size = next;
      const Criteria finer(params::edge_size = edge_size, params::facet_angle = p.facet_angle_deg,
                           params::facet_size = p.facet_size_mm, params::facet_distance = distance,
                           params::cell_radius_edge_ratio = p.cell_radius_edge_ratio,
                           params::cell_size = cell_size);
      CGAL::refine_mesh_3(c3t3, domain, finer, params::no_perturb(), params::no_exude(),
                          params::no_lloyd(), params::no_odt(), params::no_reset_c3t3());
      out.refine_steps.push_back(
          {cell_size, static_cast<long long>(c3t3.number_of_cells_in_complex()), watch.seconds()});
      out.refine_seconds += watch.seconds();
      next = ask();
    }
    if (next < 0) {
      out.stopped_before_optimisation = true;
      return out;
    }
    if (p.optimise) {
      const MeshOptimisation& o = p.optimisation;
      if (o.lloyd) {
        watch.reset();
        CGAL::lloyd_optimize_mesh_3(c3t3, domain, params::time_limit = 0,
                                    params::max_iteration_number = o.smoothing_iterations);
        out.lloyd_seconds = watch.seconds();
      }
      if (o.odt) {
        watch.reset();
        CGAL::odt_optimize_mesh_3(c3t3, domain, params::time_limit = 0,
                                  params::max_iteration_number = o.smoothing_iterations);
        out.odt_seconds = watch.seconds();
      }
      // Why rounds: the perturber stops at the first bound where one vertex cannot be moved;
      // after exudation changed the neighbourhood the next pass often gets further. The rounds
      // end early when one gains nothing or the bound is met.
      const auto exude = [&](OptimisationRound& r) {
        if (!o.exude) return;
        watch.reset();
        CGAL::exude_mesh_3(c3t3, params::time_limit = 0, params::sliver_bound = o.sliver_bound_deg);
        r.exude_seconds = watch.seconds();
        out.exude_seconds += r.exude_seconds;
      };
      const auto say = [&](const std::string& line) {
        if (heartbeat.progress()) heartbeat.progress()(line);
      };
      // The rounds, then the final passes; `first` is the round that a local refinement
      // preceded (or the very first round).
      const auto optimise_rounds = [&](OptimisationRound first) {
        double previous_min = -1;
        for (int round = 0; round < std::max(1, o.rounds); ++round) {
          OptimisationRound r = round == 0 ? first : OptimisationRound{};
          if (o.perturb) {
            say(fmt::format("  perturbing slivers to {:.0f} deg ({} vertices, at most {:.0f} attempts "
                            "each), then exuding", o.sliver_bound_deg,
                            c3t3.triangulation().number_of_vertices(), o.perturb_attempts_per_vertex));
            watch.reset();
            r.perturb_bound_reached_deg = perturb_within_budget<SliverCriterion>(
                c3t3, domain, o, o.sliver_bound_deg, o.perturb_random_tries, &r.perturb_attempts);
            r.perturb_seconds = watch.seconds();
            out.perturb_seconds += r.perturb_seconds;
          }
          exude(r);
          r.min_dihedral_deg = min_dihedral_deg(c3t3);
          out.rounds.push_back(r);
          if (r.min_dihedral_deg >= o.sliver_bound_deg || r.min_dihedral_deg <= previous_min + 1e-9)
            break;
          previous_min = r.min_dihedral_deg;
        }
        // Why: the stepped perturber ends a pass at the first bound where one vertex cannot be
        // moved (the TotalSegmentator map stopped at 11 deg with ~100 tetrahedra below 12 spread
        // over every organ). One step at the documented minimum works on those tetrahedra alone
        // and tries all their vertices, whatever one of them does.
        double now = out.rounds.back().min_dihedral_deg;
        for (int pass = 0; o.perturb && pass < o.final_passes && now < o.min_dihedral_deg; ++pass) {
          OptimisationRound r;
          r.final_pass = true;
          say(fmt::format("  final pass: minimum dihedral {:.2f} deg, perturbing the tetrahedra below "
                          "{:.0f} deg ({} random tries per vertex), then exuding", now,
                          o.min_dihedral_deg, o.final_pass_random_tries));
          watch.reset();
          r.perturb_bound_reached_deg = perturb_within_budget<OneStepDihedralCriterion>(
              c3t3, domain, o, o.min_dihedral_deg, o.final_pass_random_tries, &r.perturb_attempts);
          r.perturb_seconds = watch.seconds();
          out.perturb_seconds += r.perturb_seconds;
          exude(r);
          r.min_dihedral_deg = min_dihedral_deg(c3t3);
          out.rounds.push_back(r);
          if (r.min_dihedral_deg <= now + 1e-9) break;
          now = r.min_dihedral_deg;
        }
        return now;
      };
      double now = optimise_rounds(OptimisationRound{});
      // What the perturber and the exuder cannot change: they keep every surface facet, so a flat
      // tetrahedron whose vertices all lie on an organ boundary, or a one-tetrahedron island of an
      // organ (four boundary faces), stays. Refining cells and surface facets around each such
      // tetrahedron (and nowhere else) replaces it; the rounds then shape the new cells.
      for (int step = 0; o.perturb && step < o.sliver_refinements && now < o.min_dihedral_deg; ++step) {
        const LocalRefinement local = around_slivers(c3t3, o.min_dihedral_deg, distance);
        say(fmt::format("  minimum dihedral {:.2f} deg: refining around the {} tetrahedra below {:.0f} "
                        "deg (cells and surface facets within half a longest edge of each, to 0.4 of it)",
                        now, local.centres.size(), o.min_dihedral_deg));
        const std::size_t before = c3t3.triangulation().number_of_vertices();
        watch.reset();
        const Criteria around(params::facet_size = local.size_field(), params::facet_distance = local.distance_field(),
                              params::cell_size = local.size_field());
        CGAL::refine_mesh_3(c3t3, domain, around, params::no_perturb(), params::no_exude(),
                            params::no_lloyd(), params::no_odt(), params::no_reset_c3t3());
        out.refine_seconds += watch.seconds();
        OptimisationRound first;
        first.refined_slivers = static_cast<int>(local.centres.size());
        first.refined_points = static_cast<long long>(c3t3.triangulation().number_of_vertices()) -
                               static_cast<long long>(before);
        if (first.refined_points == 0) break;  // nothing changed: the rounds would end the same
        now = optimise_rounds(first);
      }
    }
  }

  const Triangulation& tr = c3t3.triangulation();
  std::unordered_map<Triangulation::Vertex_handle, int> index_of;
  auto vertex_index = [&](Triangulation::Vertex_handle v) {
    auto [it, inserted] = index_of.emplace(v, static_cast<int>(out.points.size()));
    if (inserted) {
      const auto& point = tr.point(v);
      out.points.push_back({CGAL::to_double(point.x()), CGAL::to_double(point.y()),
                            CGAL::to_double(point.z())});
    }
    return it->second;
  };

  out.cells.reserve(c3t3.number_of_cells_in_complex());
  for (auto cit = c3t3.cells_in_complex_begin(); cit != c3t3.cells_in_complex_end(); ++cit) {
    std::array<int, 4> cell{};
    for (int i = 0; i < 4; ++i) cell[i] = vertex_index(cit->vertex(i));
    out.cells.push_back(cell);
    out.cell_subdomain.push_back(static_cast<int>(c3t3.subdomain_index(cit)));
  }

  auto subdomain_of = [&](Triangulation::Cell_handle c) {
    return c3t3.is_in_complex(c) ? static_cast<int>(c3t3.subdomain_index(c)) : 0;
  };
  out.facets.reserve(c3t3.number_of_facets_in_complex());
  for (auto fit = c3t3.facets_in_complex_begin(); fit != c3t3.facets_in_complex_end(); ++fit) {
    Triangulation::Facet facet = *fit;
    if (!c3t3.is_in_complex(facet.first)) facet = tr.mirror_facet(facet);
    const Triangulation::Cell_handle cell = facet.first;
    const int i = facet.second;
    RawFacet raw;
    for (int k = 0; k < 3; ++k) raw.v[k] = vertex_index(cell->vertex(Triangulation::vertex_triple_index(i, k)));
    raw.opposite = vertex_index(cell->vertex(i));
    raw.inside = subdomain_of(cell);
    const Triangulation::Facet mirror = tr.mirror_facet(facet);
    raw.outside = tr.is_infinite(mirror.first) ? 0 : subdomain_of(mirror.first);
    const auto patch = c3t3.surface_patch_index(facet);
    raw.patch = {static_cast<int>(patch.first), static_cast<int>(patch.second)};
    out.facets.push_back(raw);
  }
  return out;
}

}  // namespace prostasim::meshing::detail
