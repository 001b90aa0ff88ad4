#include "prostasim/diagnosis/calculix_truth.hpp"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <set>
#include <sstream>

#include <fmt/format.h>

#include "prostasim/contact/guide.hpp"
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

CalculixTruthRun calculix_indentation_truth(const IndentationCase& c, const EffectValues& hidden,
                                            const CalculixTruthOptions& o) {
  PROSTASIM_CHECK(o.increments >= 1, pipeline::UsageError, "--truth-increments must be >= 1");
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

  // 2. The instruments' samples; at each, the contact points on the guide and their nodes.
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

  // 3. The deck: one step per sample whose driven displacements moved (the hold repeats the
  //    last state), the markers' tetrahedra's nodes printed.
  fem::CalculixHistory deck;
  deck.fixed_nodes.assign(fixed_set.begin(), fixed_set.end());
  deck.springs = model.springs;
  for (const auto& [n, k] : entry) deck.driven_nodes.push_back(n);
  const auto embedded = contact::embed_markers(model.mesh, c.markers, c.settings.marker_projection_tolerance_mm,
                                               model.source);
  std::set<int> output_set;
  for (const auto& m : embedded) output_set.insert(m.point.nodes.begin(), m.point.nodes.end());
  deck.output_nodes.assign(output_set.begin(), output_set.end());
  std::vector<int> step_of_sample(samples.size(), 0);  // 0: the reference state
  for (std::size_t k = 1; k < samples.size(); ++k) {
    std::vector<Eigen::Vector3d> values;
    for (int n : deck.driven_nodes) values.push_back(history.displacement_at(column.at(n), samples[k]));
    double moved = 0.0;
    const std::vector<Eigen::Vector3d> previous =
        deck.driven_displacement_mm.empty() ? std::vector<Eigen::Vector3d>(values.size(), Eigen::Vector3d::Zero())
                                            : deck.driven_displacement_mm.back();
    for (std::size_t i = 0; i < values.size(); ++i) moved = std::max(moved, (values[i] - previous[i]).norm());
    if (moved > 1e-12) deck.driven_displacement_mm.push_back(std::move(values));
    step_of_sample[k] = static_cast<int>(deck.driven_displacement_mm.size());
  }
  const int steps = static_cast<int>(deck.driven_displacement_mm.size());
  PROSTASIM_CHECK(steps > 0, pipeline::InputError, "--truth calculix: the linear run's driven nodes never move");
  // A node is driven from the step of the sample at which it first touches (the step that ends
  // there), free before: before contact nothing holds it to the linear run's path.
  for (const auto& [n, k] : entry) {
    const bool has_step = k > 0 && step_of_sample[k] > step_of_sample[k - 1];
    deck.driven_from_step.push_back(has_step ? step_of_sample[k] - 1 : step_of_sample[k]);
  }
  std::map<int, fem::Material> materials = model.materials;
  for (auto& [organ, m] : materials) m.law = o.neo_hookean ? fem::ElementFormulation::neo_hookean : fem::ElementFormulation::linear;
  fem::CalculixDeckOptions options;
  options.increments = o.increments;
  options.residual_tolerance = o.residual_tolerance;
  const fs::path dir = o.work_dir.empty() ? fs::temp_directory_path() / fmt::format("prostasim_twin_calculix_{}", ::getpid())
                                          : o.work_dir;
  fs::create_directories(dir);
  fem::write_calculix_history_inp(dir / "truth.inp", model.mesh, materials, deck, options);
  std::cout << fmt::format("truth: CalculiX {} ({}), {} driven nodes, {} steps of {} to {:.1f} s; running ccx in {}\n",
                           version, o.neo_hookean ? "NLGEOM, NEO HOOKE" : "linear elastic", deck.driven_nodes.size(),
                           steps, samples.size(), end, dir.string());
  const fem::CalculixRun run = [&] {
    // ccx runs for minutes at the study's travel and prints to its own log: a line after each 5 s.
    const pipeline::Heartbeat heartbeat(pipeline::print_progress_line, [&](double seconds) {
      return fmt::format("truth: ccx running, at step {} of {}, {:.0f} s so far",
                         calculix_status(dir / "truth.sta").last_step, steps, seconds);
    });
    return fem::run_calculix(dir / "truth.inp", 1);
  }();
  const auto [increments, most_iterations, last_step] = calculix_status(dir / "truth.sta");
  std::vector<fem::CalculixStepOutput> outputs;
  std::string failure = run.exit_code != 0 ? fmt::format("ccx exit {}", run.exit_code) : last_error_line(run.log);
  if (failure.empty()) {
    try {
      outputs = fem::read_calculix_history_dat(dir / "truth.dat", deck.output_nodes, steps);
    } catch (const pipeline::InputError& e) {
      failure = e.what();
    }
  }
  if (!failure.empty()) {
    throw pipeline::InputError(fmt::format(
        "--truth calculix: CalculiX did not converge ({}; {} increments converged of the {} steps, guide travel {:.2f} "
        "mm at the end); see {} and {}. Raise --truth-increments (now {}) or lower --travel-mm",
        failure, increments, steps, history.guide_depth_mm.back(), run.log.string(), (dir / "truth.sta").string(),
        o.increments));
  }
  std::cout << fmt::format("truth: ccx converged, {} increments (at most {} iterations) in {:.1f} s (linear run and "
                           "ccx {:.1f} s)\n",
                           increments, most_iterations, run.seconds, watch.seconds());
  fs::remove_all(dir);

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
    if (step_of_sample[k] > 0) {
      const fem::CalculixStepOutput& out = outputs[static_cast<std::size_t>(step_of_sample[k] - 1)];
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
                   {"nlgeom", o.neo_hookean},
                   {"material", o.neo_hookean ? "*HYPERELASTIC, NEO HOOKE: C10 = E/(4(1+nu)), D1 = 6(1-2nu)/E per organ"
                                              : "*ELASTIC: E, nu per organ"},
                   {"load", "the guide's contact nodes driven along their displacement history in the model's linear run, "
                            "each from the first instrument sample at which it touches the guide (free before)"},
                   {"driven_nodes", deck.driven_nodes.size()},
                   {"fixed_nodes", deck.fixed_nodes.size()},
                   {"spring_nodes", deck.springs.size()},
                   {"contact_tolerance_mm", o.contact_tolerance_mm},
                   {"steps", steps},
                   {"samples", samples.size()},
                   {"increments_per_step", o.increments},
                   {"increments", increments},
                   {"max_iterations_per_increment", most_iterations},
                   {"residual_tolerance", o.residual_tolerance},
                   {"final_force_mN", p.force_mN.back()},
                   {"linear_run_final_force_mN", history.force_mN.back()}};
  return result;
}

}  // namespace prostasim::diagnosis
