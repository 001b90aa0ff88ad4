#include "prostasim/diagnosis/calculix_truth.hpp"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <set>
#include <sstream>

#include <fmt/format.h>

#include "prostasim/contact/contact_surface.hpp"
#include "prostasim/contact/guide.hpp"
#include "prostasim/diagnosis/calculix_guide_mesh.hpp"
#include "prostasim/diagnosis/calculix_run_cache.hpp"
#include "prostasim/diagnosis/effect_relaxation.hpp"
#include "prostasim/diagnosis/instrument_noise.hpp"
#include "prostasim/fem/calculix_io.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/heartbeat.hpp"
#include "prostasim/pipeline/timing.hpp"
#include "prostasim/scenario/guide_actor.hpp"

namespace fs = std::filesystem;

namespace prostasim::diagnosis {

std::string calculix_version() {
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(::popen("ccx -v 2>&1", "r"), ::pclose);
  std::string text;
  if (pipe) {
    std::array<char, 256> buffer{};
    while (std::fgets(buffer.data(), buffer.size(), pipe.get())) text += buffer.data();
  }
  const auto at = text.find("Version");
  PROSTASIM_CHECK(at != std::string::npos, pipeline::InputError,
                  "--truth calculix needs CalculiX's ccx on the PATH (Debian: apt install calculix-ccx); it was "
                  "not found. Install it, or choose --truth same or fine-mesh");
  std::istringstream words(text.substr(at + 7));
  std::string version;
  words >> version;
  return version;
}

namespace {

// The hidden effects split into those that change the model ccx runs on and the relaxation;
// refused when ccx cannot make them.
EffectValues structural_hidden(const EffectValues& hidden, const CalculixTruthOptions& o) {
  EffectValues structural;
  for (const auto& [name, value] : hidden) {
    PROSTASIM_CHECK(name != effect_names::hyperelastic_material, pipeline::InputError,
                    fmt::format("--truth calculix makes the data with the law of --truth-law ({}); leave "
                                "hyperelastic_material out of the hidden effects",
                                o.neo_hookean ? "neo_hookean" : "linear"));
    if (name != effect_names::viscoelastic_relaxation) structural[name] = value;
  }
  return structural;
}

// Converged increments and the most Newton iterations of one in ccx's status file.
// What ccx's status file says so far: converged increments, the most iterations one took, and the
// step of the last one (the file grows while ccx runs).
struct CalculixStatus {
  int increments = 0, most_iterations = 0, last_step = 0;
};
CalculixStatus calculix_status(const fs::path& sta) {
  std::ifstream in(sta);
  std::string line;
  CalculixStatus status;
  while (std::getline(in, line)) {
    std::istringstream fields(line);
    int step = 0, inc = 0, attempt = 0, iterations = 0;
    if (fields >> step >> inc >> attempt >> iterations) {
      ++status.increments;
      status.most_iterations = std::max(status.most_iterations, iterations);
      status.last_step = step;
    }
  }
  return status;
}

std::string last_error_line(const fs::path& log) {
  std::ifstream in(log);
  std::string line, last;
  while (std::getline(in, line))
    if (line.find("ERROR") != std::string::npos) last = line;
  return last;
}

}  // namespace

namespace {

// A deck and how to read it back: the steps, the sample each ends, the ccx node numbers of the
// contact points, and what made it, for truth.json.
struct TruthDeck {
  int steps = 0;
  std::vector<int> step_of_sample;  // 0: the reference state
  std::vector<int> output_nodes;
  fem::CalculixPointIds points;
  nlohmann::json record = nlohmann::json::object();
};

// The nodes ccx prints: those of the markers' tetrahedra.
std::vector<int> marker_nodes(const std::vector<contact::EmbeddedMarker>& embedded) {
  std::set<int> output_set;
  for (const auto& m : embedded) output_set.insert(m.point.nodes.begin(), m.point.nodes.end());
  return {output_set.begin(), output_set.end()};
}

// Driven loading: every lumen node that touches the guide at some sample of the linear run is
// driven along its history there from the first sample at which it touches. Which nodes touch
// is read at the model's own contact points (curved or on the facets); ccx gets only the nodes,
// so the deck needs no point positions.
TruthDeck driven_deck(const IndentationCase& c, const scenario::ScenarioModel& model, const scenario::GuidePlacement& guide,
                      const IndentationPrediction& history, const std::map<int, std::size_t>& column,
                      const std::vector<double>& samples, const std::set<int>& fixed_set,
                      const std::vector<contact::EmbeddedMarker>& embedded, const std::map<int, fem::Material>& materials,
                      const fem::CalculixDeckOptions& options, const CalculixTruthOptions& o, const fs::path& inp) {
  std::map<int, std::size_t> entry;  // driven node -> the first sample at which it touches
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const double t = samples[k];
    const Eigen::Vector3d offset = history.depth_at(t) * guide.travel_direction;
    for (const auto& p : guide.surface) {
      Eigen::Vector3d x = p.position_mm;
      for (std::size_t a = 0; a < p.nodes.size(); ++a)
        x += p.weights[a] * history.displacement_at(column.at(p.nodes[a]), t);
      if (contact::guide_signed_distance(guide.geometry, offset, x).signed_distance_mm > o.contact_tolerance_mm)
        continue;
      for (std::size_t a = 0; a < p.nodes.size(); ++a)
        if (p.weights[a] > 0.0 && !fixed_set.count(p.nodes[a])) entry.emplace(p.nodes[a], k);
    }
  }
  PROSTASIM_CHECK(!entry.empty(), pipeline::InputError,
                  fmt::format("--truth calculix: the guide touches no lumen node in the linear run of {} (raise "
                              "--travel-mm)",
                              c.model.source));

  // One step per sample whose driven displacements moved (the hold repeats the last state).
  fem::CalculixHistory deck;
  deck.fixed_nodes.assign(fixed_set.begin(), fixed_set.end());
  deck.springs = model.springs;
  for (const auto& [n, k] : entry) deck.driven_nodes.push_back(n);
  deck.output_nodes = marker_nodes(embedded);
  TruthDeck out;
  out.step_of_sample.assign(samples.size(), 0);
  for (std::size_t k = 1; k < samples.size(); ++k) {
    std::vector<Eigen::Vector3d> values;
    for (int n : deck.driven_nodes) values.push_back(history.displacement_at(column.at(n), samples[k]));
    double moved = 0.0;
    const std::vector<Eigen::Vector3d> previous =
        deck.driven_displacement_mm.empty() ? std::vector<Eigen::Vector3d>(values.size(), Eigen::Vector3d::Zero())
                                            : deck.driven_displacement_mm.back();
    for (std::size_t i = 0; i < values.size(); ++i) moved = std::max(moved, (values[i] - previous[i]).norm());
    if (moved > 1e-12) deck.driven_displacement_mm.push_back(std::move(values));
    out.step_of_sample[k] = static_cast<int>(deck.driven_displacement_mm.size());
  }
  out.steps = static_cast<int>(deck.driven_displacement_mm.size());
  PROSTASIM_CHECK(out.steps > 0, pipeline::InputError, "--truth calculix: the linear run's driven nodes never move");
  // A node is driven from the step of the sample at which it first touches (the step that ends
  // there), free before: before contact nothing holds it to the linear run's path.
  for (const auto& [n, k] : entry) {
    const bool has_step = k > 0 && out.step_of_sample[k] > out.step_of_sample[k - 1];
    deck.driven_from_step.push_back(has_step ? out.step_of_sample[k] - 1 : out.step_of_sample[k]);
  }
  fem::write_calculix_history_inp(inp, model.mesh, materials, deck, options);
  out.output_nodes = deck.output_nodes;
  out.record = {{"load", "the guide's contact nodes driven along their displacement history in the model's linear run, "
                         "each from the first instrument sample at which it touches the guide (free before)"},
                {"contact_surface_shape", contact::surface_shape_name(c.settings.guide.surface_shape)},
                {"driven_nodes", deck.driven_nodes.size()},
                {"fixed_nodes", deck.fixed_nodes.size()},
                {"spring_nodes", deck.springs.size()},
                {"contact_tolerance_mm", o.contact_tolerance_mm}};
  return out;
}

// The depths the guide passes through: the samples' and a 0.25 mm grid between their extremes
// (as the guide actor keeps its candidate points).
std::vector<double> travel_depths(const IndentationPrediction& history, const std::vector<double>& samples) {
  double lo = 0.0, hi = 0.0;
  for (double t : samples) {
    lo = std::min(lo, history.depth_at(t));
    hi = std::max(hi, history.depth_at(t));
  }
  std::vector<double> depths;
  for (double d = lo; d < hi; d += 0.25) depths.push_back(d);
  depths.push_back(hi);
  return depths;
}

// The point of `surface` at grid place (i, j) of a triangle subdivided k times (the key of
// contact::sample_surface_points: the nodes with their integer barycentric numerators).
using PointKey = std::vector<std::pair<int, int>>;
PointKey point_key(const std::array<int, 3>& nodes, int i, int j, int k) {
  const int counts[3] = {i, j, k - i - j};
  PointKey key;
  for (int a = 0; a < 3; ++a)
    if (counts[a] > 0) key.emplace_back(nodes[static_cast<std::size_t>(a)], counts[a]);
  std::sort(key.begin(), key.end());
  return key;
}

// Contact loading: the guide a rigid body in ccx's frictionless contact with the points the
// model's guide contact uses (the lumen's surface points within reach along the travel, those
// with a node that is not fixed: every point of the lumen triangles holding one), the guide
// meshed where the model's linear run touches it; one step per sample at which it moved.
TruthDeck contact_deck(const IndentationCase& c, const scenario::ScenarioModel& model, const scenario::GuidePlacement& guide,
                       const IndentationPrediction& history, const std::map<int, std::size_t>& column,
                       const std::vector<double>& samples, const std::set<int>& fixed_set,
                       const std::vector<contact::EmbeddedMarker>& embedded, const std::map<int, fem::Material>& materials,
                       const fem::CalculixDeckOptions& options, const CalculixTruthOptions& o, const fs::path& inp,
                       std::vector<contact::SurfacePoint>& points) {
  const std::vector<double> depths = travel_depths(history, samples);
  const double reach = c.settings.guide.contact.reach_margin_mm;
  const int k = c.settings.guide.surface_subdivision;
  std::map<PointKey, std::size_t> index;  // into guide.surface
  for (std::size_t i = 0; i < guide.surface.size(); ++i) {
    const auto& p = guide.surface[i];
    PointKey key;
    for (std::size_t a = 0; a < p.nodes.size(); ++a)
      key.emplace_back(p.nodes[a], static_cast<int>(std::lround(p.weights[a] * k)));
    std::sort(key.begin(), key.end());
    index[key] = i;
  }
  std::vector<bool> candidate(guide.surface.size(), false);
  for (std::size_t i = 0; i < guide.surface.size(); ++i) {
    const auto& p = guide.surface[i];
    double nearest = std::numeric_limits<double>::infinity();
    for (double d : depths)
      nearest = std::min(nearest, contact::guide_signed_distance(guide.geometry, d * guide.travel_direction, p.position_mm)
                                      .signed_distance_mm);
    const bool movable = std::any_of(p.nodes.begin(), p.nodes.end(), [&](int n) { return !fixed_set.count(n); });
    candidate[i] = nearest < reach && movable;
  }
  // The subdivided triangles of every lumen triangle holding a candidate.
  fem::CalculixContactHistory deck;
  std::map<std::size_t, int> slave;  // guide.surface index -> slave point
  auto slave_point = [&](std::size_t i) {
    const auto [it, inserted] = slave.try_emplace(i, static_cast<int>(points.size()));
    if (inserted) {
      points.push_back(guide.surface[i]);
      deck.slave_points.push_back({guide.surface[i].nodes, guide.surface[i].weights, std::nullopt});
      // Curved contact points sit off their triangle: ccx's point node goes where the model's is
      // (facets: sum of weight x node, as ccx computes it, so those decks keep their bytes).
      if (c.settings.guide.surface_shape == contact::SurfaceShape::curved)
        deck.slave_points.back().position_mm = guide.surface[i].position_mm;
    }
    return it->second;
  };
  int candidates = 0;
  for (bool b : candidate) candidates += b;
  for (const contact::BoundaryTriangle& tri :
       contact::boundary_triangles(model.mesh, model.node_set(c.settings.guide.contact_node_set))) {
    auto at = [&](int i, int j) { return index.at(point_key(tri.nodes, i, j, k)); };
    bool holds = false;
    for (int i = 0; i <= k; ++i)
      for (int j = 0; j <= k - i; ++j) holds = holds || candidate[at(i, j)];
    if (!holds) continue;
    const auto& tet = model.mesh.tets[static_cast<std::size_t>(tri.tet)];
    const int behind = *std::find_if(tet.begin(), tet.end(), [&](int n) {
      return std::find(tri.nodes.begin(), tri.nodes.end(), n) == tri.nodes.end();
    });
    for (int i = 0; i < k; ++i)
      for (int j = 0; j < k - i; ++j) {
        deck.slave_facets.push_back({{slave_point(at(i, j)), slave_point(at(i + 1, j)), slave_point(at(i, j + 1))}, behind});
        if (i + j + 2 <= k)
          deck.slave_facets.push_back(
              {{slave_point(at(i + 1, j)), slave_point(at(i + 1, j + 1)), slave_point(at(i, j + 1))}, behind});
      }
  }
  PROSTASIM_CHECK(candidates > 0, pipeline::InputError,
                  fmt::format("--truth calculix: no lumen point of {} comes within {} mm of the guide along its travel "
                              "(raise --travel-mm)",
                              c.model.source, reach));
  // Where the model's linear run touches the guide: the guide's mesh covers it, with a margin.
  std::vector<Eigen::Vector3d> touching, offsets;
  for (double t : samples) {
    const Eigen::Vector3d offset = history.depth_at(t) * guide.travel_direction;
    for (const auto& p : points) {
      Eigen::Vector3d x = p.position_mm;
      for (std::size_t a = 0; a < p.nodes.size(); ++a) x += p.weights[a] * history.displacement_at(column.at(p.nodes[a]), t);
      if (contact::guide_signed_distance(guide.geometry, offset, x).signed_distance_mm > o.contact_tolerance_mm) continue;
      touching.push_back(x);
      offsets.push_back(offset);
    }
  }
  GuideMeshOptions mesh_options;
  mesh_options.segments = o.guide_segments;
  mesh_options.margin_mm = o.guide_margin_mm;
  const GuideMesh mesh = mesh_guide_surface(guide.geometry, guide.travel_direction, touching, offsets, mesh_options);
  deck.body_nodes_mm = mesh.nodes_mm;
  deck.body_wedges = mesh.wedges;
  deck.fixed_nodes.assign(fixed_set.begin(), fixed_set.end());
  deck.springs = model.springs;
  deck.penalty_kpa_per_mm = o.contact_penalty_kpa_per_mm;
  deck.output_nodes = marker_nodes(embedded);
  TruthDeck out;
  out.step_of_sample.assign(samples.size(), 0);
  double previous = 0.0;
  for (std::size_t s = 1; s < samples.size(); ++s) {
    const double depth = history.depth_at(samples[s]);
    if (std::abs(depth - previous) > 1e-12) {
      deck.body_displacement_mm.push_back(depth * guide.travel_direction);
      previous = depth;
    }
    out.step_of_sample[s] = static_cast<int>(deck.body_displacement_mm.size());
  }
  out.steps = static_cast<int>(deck.body_displacement_mm.size());
  PROSTASIM_CHECK(out.steps > 0, pipeline::InputError, "--truth calculix: the guide never moves (raise --travel-mm)");
  out.points = fem::write_calculix_contact_history_inp(inp, model.mesh, materials, deck, options);
  out.output_nodes = deck.output_nodes;
  out.record = {{"load", "the guide a rigid body (its hemispherical tip and cylinder meshed as C3D6 wedges where the "
                         "model's linear run touches it, every node moved along the guide's travel) in CalculiX's "
                         "frictionless node-to-surface penalty contact with the lumen's surface points the model's "
                         "guide contact uses (each a node tied to its tissue nodes by *EQUATION)"},
                {"contact_candidates", candidates},
                {"contact_surface_shape", contact::surface_shape_name(c.settings.guide.surface_shape)},
                {"contact_points", points.size()},
                {"fixed_nodes", deck.fixed_nodes.size()},
                {"spring_nodes", deck.springs.size()},
                {"contact_penalty_kpa_per_mm", deck.penalty_kpa_per_mm},
                {"contact_tension_kpa", deck.tension_kpa},
                {"residual_tolerance", deck.residual_tolerance},
                {"correction_tolerance", deck.correction_tolerance},
                {"reach_mm", reach},
                {"contact_tolerance_mm", o.contact_tolerance_mm},
                {"guide",
                 {{"tip_centre_mm", {guide.geometry.tip_centre_mm().x(), guide.geometry.tip_centre_mm().y(),
                                     guide.geometry.tip_centre_mm().z()}},
                  {"axis", {guide.geometry.axis.x(), guide.geometry.axis.y(), guide.geometry.axis.z()}},
                  {"radius_mm", guide.geometry.radius_mm},
                  {"travel_direction", {guide.travel_direction.x(), guide.travel_direction.y(), guide.travel_direction.z()}}}},
                {"guide_mesh",
                 {{"segments", o.guide_segments},
                  {"margin_mm", o.guide_margin_mm},
                  {"wedges", mesh.wedges.size()},
                  {"nodes", mesh.nodes_mm.size()},
                  {"rows", mesh.rows},
                  {"columns", mesh.columns},
                  {"whole_circle", mesh.whole_circle},
                  {"angle_from_deg", mesh.angle_from_rad * 180.0 / M_PI},
                  {"angle_to_deg", mesh.angle_to_rad * 180.0 / M_PI},
                  {"arc_from_mm", mesh.arc_from_mm},
                  {"arc_to_mm", mesh.arc_to_mm},
                  {"element", "C3D15"}}}};
  return out;
}

}  // namespace

CalculixTruthRun calculix_indentation_truth(const IndentationCase& c, const EffectValues& hidden,
                                            const CalculixTruthOptions& o) {
  PROSTASIM_CHECK(o.increments >= 1, pipeline::UsageError, "--truth-increments must be >= 1");
  PROSTASIM_CHECK(o.loading == "driven" || o.loading == "contact", pipeline::UsageError,
                  fmt::format("--truth-loading \"{}\": give driven or contact", o.loading));
  const bool by_contact = o.loading == "contact";
  const std::string version = calculix_version();
  const EffectValues structural = structural_hidden(hidden, o);
  const auto& specs = c.forward->candidates();
  const scenario::ScenarioModel model =
      apply_structural_effects(c.model, structural, specs, c.forward->options().interface_pair);

  // 1. The project's linear run with the lumen nodes as extra markers (a marker at a node
  //    interpolates that node's displacement): their histories and the guide's depth.
  const scenario::GuidePlacement guide = scenario::place_guide(c.model, c.settings.guide);
  std::set<int> surface_set;
  for (const auto& p : guide.surface) surface_set.insert(p.nodes.begin(), p.nodes.end());
  const std::vector<int> surface_nodes(surface_set.begin(), surface_set.end());
  int next_id = 0;
  for (const auto& m : c.markers) next_id = std::max(next_id, m.id + 1);
  std::vector<contact::MarkerDefinition> with_nodes = c.markers;
  for (int n : surface_nodes) with_nodes.push_back({next_id + n, c.model.mesh.nodes[n]});
  IndentationForward linear(c.model, c.settings, with_nodes, c.forward->options());
  pipeline::Stopwatch watch;
  const IndentationPrediction history = linear.predict(structural);
  std::map<int, std::size_t> column;  // node -> marker index in `history`
  for (int n : surface_nodes) column[n] = history.marker_index(next_id + n);

  // 2. The instruments' samples, the fixed nodes, the markers' embedding.
  const double end = history.time_s.back();
  std::set<double> sample_set;
  for (double interval : {c.noise.marker_interval_s, c.noise.force_interval_s})
    for (double t : instrument_sample_times(end, interval)) sample_set.insert(t);
  const std::vector<double> samples(sample_set.begin(), sample_set.end());
  const std::set<int> fixed_set = [&] {
    std::set<int> s(model.fixed_nodes.begin(), model.fixed_nodes.end());
    for (std::size_t t = 0; t < model.mesh.tets.size(); ++t)
      if (std::find(model.rigid_organs.begin(), model.rigid_organs.end(), model.mesh.tet_organ[t]) !=
          model.rigid_organs.end())
        s.insert(model.mesh.tets[t].begin(), model.mesh.tets[t].end());
    return s;
  }();
  const auto embedded = contact::embed_markers(model.mesh, c.markers, c.settings.marker_projection_tolerance_mm,
                                               model.source);

  // 3. The deck: one step per sample at which the load moved (the hold repeats the last state),
  //    the markers' tetrahedra's nodes printed.
  std::map<int, fem::Material> materials = model.materials;
  for (auto& [organ, m] : materials) m.law = o.neo_hookean ? fem::ElementFormulation::neo_hookean : fem::ElementFormulation::linear;
  fem::CalculixDeckOptions options;
  options.increments = o.increments;
  options.residual_tolerance = o.residual_tolerance;
  const bool temporary = o.work_dir.empty();
  const fs::path dir = temporary ? fs::temp_directory_path() / fmt::format("prostasim_twin_calculix_{}", ::getpid())
                                 : o.work_dir;
  fs::create_directories(dir);
  std::vector<contact::SurfacePoint> points;  // contact loading: the tissue points in contact
  const TruthDeck deck =
      by_contact ? contact_deck(c, model, guide, history, column, samples, fixed_set, embedded, materials, options, o,
                                dir / "truth.inp", points)
                 : driven_deck(c, model, guide, history, column, samples, fixed_set, embedded, materials, options, o,
                               dir / "truth.inp");
  const int steps = deck.steps;
  std::cout << fmt::format("truth: CalculiX {} ({}), {}, {} steps of {} to {:.1f} s; running ccx in {}\n", version,
                           o.neo_hookean ? "NLGEOM, NEO HOOKE" : "linear elastic",
                           by_contact ? fmt::format("the guide in contact with {} points", points.size())
                                      : fmt::format("{} driven nodes", deck.record.at("driven_nodes").get<std::size_t>()),
                           steps, samples.size(), end, dir.string());
  // One thread: the same bytes every run, which is also what lets a finished run be reused.
  constexpr int ccx_threads = 1;
  const CalculixRunKey key = calculix_run_key(dir / "truth.inp", version, ccx_threads);
  const bool reused = !o.cache_dir.empty() && reuse_calculix_run(o.cache_dir, key, dir / "truth.inp");
  const fem::CalculixRun run = [&] {
    if (reused) {
      std::cout << fmt::format("truth: ccx's run of this deck (sha256 {}) reused from {}\n", key.deck_sha256,
                               o.cache_dir.string());
      return fem::CalculixRun{0, 0.0, dir / "truth.ccx.log"};
    }
    // ccx runs for minutes at the study's travel and prints to its own log: a line after each 5 s.
    const pipeline::Heartbeat heartbeat(pipeline::print_progress_line, [&](double seconds) {
      return fmt::format("truth: ccx running, at step {} of {}, {:.0f} s so far",
                         calculix_status(dir / "truth.sta").last_step, steps, seconds);
    });
    return fem::run_calculix(dir / "truth.inp", ccx_threads);
  }();
  const auto [increments, most_iterations, last_step] = calculix_status(dir / "truth.sta");
  std::vector<fem::CalculixStepOutput> outputs;
  std::string failure = run.exit_code != 0 ? fmt::format("ccx exit {}", run.exit_code) : last_error_line(run.log);
  if (failure.empty()) {
    try {
      outputs = fem::read_calculix_history_dat(dir / "truth.dat", deck.output_nodes, steps, deck.points);
    } catch (const pipeline::InputError& e) {
      failure = e.what();
    }
  }
  if (!failure.empty()) {
    throw pipeline::InputError(fmt::format(
        "--truth calculix: CalculiX did not converge ({}; {} increments converged, the last in step {} of {}; guide "
        "travel {:.2f} mm at the end); see {} and {}. Raise --truth-increments (now {}) or lower --travel-mm",
        failure, increments, last_step, steps, history.guide_depth_mm.back(), run.log.string(),
        (dir / "truth.sta").string(), o.increments));
  }
  if (!reused && !o.cache_dir.empty()) keep_calculix_run(o.cache_dir, key, dir / "truth.inp");
  std::cout << fmt::format("truth: ccx converged, {} increments (at most {} iterations) in {:.1f} s (linear run and "
                           "ccx {:.1f} s)\n",
                           increments, most_iterations, run.seconds, watch.seconds());
  if (temporary) fs::remove_all(dir);

  // 4. The prediction at the samples: markers by the model's embedding, force along the travel.
  std::map<int, std::size_t> output_index;
  for (std::size_t i = 0; i < deck.output_nodes.size(); ++i) output_index[deck.output_nodes[i]] = i;
  CalculixTruthRun result;
  IndentationPrediction& p = result.prediction;
  p.time_s = samples;
  for (const auto& m : embedded) p.marker_ids.push_back(m.marker.id);
  for (std::size_t k = 0; k < samples.size(); ++k) {
    std::vector<Eigen::Vector3d> markers(embedded.size(), Eigen::Vector3d::Zero());
    double force = 0.0;
    if (deck.step_of_sample[k] > 0) {
      const fem::CalculixStepOutput& out = outputs[static_cast<std::size_t>(deck.step_of_sample[k] - 1)];
      for (std::size_t m = 0; m < embedded.size(); ++m)
        for (int a = 0; a < 4; ++a)
          markers[m] += embedded[m].point.weights[a] * out.displacement_mm[output_index.at(embedded[m].point.nodes[a])];
      force = out.total_reaction_mN.dot(guide.travel_direction);
    }
    p.displacement_mm.push_back(std::move(markers));
    p.force_mN.push_back(force);
    p.guide_depth_mm.push_back(history.depth_at(samples[k]));
  }
  const auto relaxation = hidden.find(effect_names::viscoelastic_relaxation);
  if (relaxation != hidden.end() && relaxation->second.at(1) != 0.0)
    p.force_mN = relax_force(p.time_s, p.force_mN, relaxation->second.at(0), relaxation->second.at(1));
  result.record = {{"law", o.neo_hookean ? "neo_hookean" : "linear"},
                   {"ccx_version", version},
                   {"deck_sha256", key.deck_sha256},
                   {"ccx_reused", reused},
                   {"nlgeom", o.neo_hookean},
                   {"material", o.neo_hookean ? "*HYPERELASTIC, NEO HOOKE: C10 = E/(4(1+nu)), D1 = 6(1-2nu)/E per organ"
                                              : "*ELASTIC: E, nu per organ"},
                   {"loading", o.loading},
                   {"steps", steps},
                   {"samples", samples.size()},
                   {"increments_per_step", o.increments},
                   {"increments", increments},
                   {"max_iterations_per_increment", most_iterations},
                   {"residual_tolerance", o.residual_tolerance},
                   {"final_force_mN", p.force_mN.back()},
                   {"linear_run_final_force_mN", history.force_mN.back()}};
  result.record.update(deck.record);
  if (by_contact) {
    // How far the tissue points end up inside the exact guide (penalty and facets together), and
    // how many touch it at the end.
    double worst = 0.0;
    int touching = 0;
    for (std::size_t k = 0; k < samples.size(); ++k) {
      if (deck.step_of_sample[k] == 0) continue;
      const fem::CalculixStepOutput& out = outputs[static_cast<std::size_t>(deck.step_of_sample[k] - 1)];
      const Eigen::Vector3d offset = history.depth_at(samples[k]) * guide.travel_direction;
      int count = 0;
      for (std::size_t i = 0; i < points.size(); ++i) {
        const double d = contact::guide_signed_distance(guide.geometry, offset,
                                                        points[i].position_mm + out.point_displacement_mm[i])
                             .signed_distance_mm;
        worst = std::max(worst, -d);
        if (d < 1e-3) ++count;
      }
      touching = count;
    }
    result.record["max_penetration_mm"] = worst;
    result.record["final_touching_points"] = touching;
  }
  return result;
}

}  // namespace prostasim::diagnosis
