#include "prostasim/scenario/scenario_simulation.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>

#include <fmt/format.h>

#include "prostasim/fem/vtu_series.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/timing.hpp"
#include "prostasim/scenario/condensed_tissue.hpp"
#include "prostasim/scenario/guide_pose.hpp"
#include "prostasim/scenario/needle_actor.hpp"
#include "prostasim/scenario/simulation_output.hpp"

namespace prostasim::scenario {
namespace {

nlohmann::json vec(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

std::unique_ptr<TissueBackend> make_backend(const fem::ElasticBody& body, const ScenarioModel& model,
                                            const ScenarioSettings& s, bool eager_responses) {
  if (s.mode == SimulationMode::dynamic) {
    DynamicTissueOptions o;
    o.integrator.time_step_s = s.time_step_s;
    o.integrator.mass = s.mass.value_or(model.mass);
    o.integrator.rayleigh_alpha_per_s = s.rayleigh_alpha_per_s.value_or(model.rayleigh_alpha_per_s);
    o.integrator.rayleigh_beta_s = s.rayleigh_beta_s.value_or(model.rayleigh_beta_s);
    // The dynamic stage is a thousand back-solves on one factor: CHOLMOD's NESDIS leaves 5 % less
    // fill than METIS on the phantom (3.28 M against 3.45 M entries) and the back-solve, bound by
    // reading the factor, took 3.0-3.3 ms of CPU against 4.5-4.9 ms in runs alternated under load
    // (docs/benchmarks/indentation.md). The one factorisation costs about the same. Nonlinear
    // bodies (refactorised in Newton, the diagnosis's neo-Hookean runs) keep METIS.
    // The back-solves also run on both cores, the factor's elimination forest in two halves
    // (fem::SubtreeSolve): same solution to rounding, same bytes whatever the threads' timing.
    if (body.is_linear()) {
      o.integrator.cholesky.ordering = fem::FillOrdering::nesdis;
      o.integrator.cholesky.split_solve = true;
    }
    return std::make_unique<DynamicTissue>(body, model.fixed_nodes, o);
  }
  CondensedTissueOptions o;
  o.time_step_s = s.time_step_s;
  o.lazy_responses = s.mode == SimulationMode::quasi_static;
  o.eager_responses = eager_responses;
  return std::make_unique<CondensedTissue>(body, model.fixed_nodes, o);
}

}  // namespace

NeedleActorSettings needle_actor_settings(const ScenarioSettings& settings, const GuidePlacement* guide,
                                          const contact::GuideTrajectory& trajectory) {
  const NeedleScenarioSettings& n = settings.needle;
  NeedleActorSettings a;
  a.needle.diameter_mm = n.diameter_mm;
  a.needle.young_modulus_kpa = n.young_modulus_kpa;
  a.needle.poisson_ratio = n.poisson_ratio;
  a.needle.length_mm = n.length_mm;
  a.needle.element_length_mm = n.element_length_mm;
  a.needle.bevel_angle_deg = n.bevel_angle_deg;
  a.kappa_bevel_per_mm = n.kappa_bevel_per_mm;
  a.shaft_friction_mN_per_mm = n.shaft_friction_mN_per_mm;
  a.speed_mm_s = n.speed_mm_s;
  a.start_time_s = n.start_time_s;
  a.depth_mm = n.depth_mm;
  a.point_spacing_mm = n.point_spacing_mm;
  a.sliding_spacing_mm = n.sliding_spacing_mm;
  a.tube_radius_mm = n.tube_radius_mm;
  a.bevel_side = n.bevel_side;
  std::vector<prostasim::needle::RotationKeyframe> keys;
  for (const auto& [key, angle] : n.rotation) keys.push_back({key, angle});
  a.rotation = prostasim::needle::RotationSchedule(
      n.rotation_key == "time_s" ? prostasim::needle::RotationSchedule::Key::time_s : prostasim::needle::RotationSchedule::Key::depth_mm,
      keys);
  if (guide) {
    const contact::GuideGeometry& g = guide->geometry;
    const Eigen::Vector3d travel = guide->travel_direction.normalized();
    a.axis = n.axis.value_or(travel).normalized();
    const Eigen::Vector3d tip = n.tip_start_mm.value_or(g.tip_centre_mm() - n.along_guide_mm * g.axis +
                                                        (g.radius_mm - n.inside_guide_mm) * a.axis);
    a.base_mm = tip - n.length_mm * a.axis;
    // The needle rides in the guide: the guide's push moves its base (along the needle axis only).
    const double along = travel.dot(a.axis);
    PROSTASIM_CHECK(trajectory.max_abs_displacement_mm() == 0.0 || std::abs(std::abs(along) - 1.0) < 1e-9,
                    pipeline::InputError,
                    "needle: with a moving guide the needle axis must be the guide's travel direction "
                    "(the insertion device moves the base along the needle axis only)");
    a.carrier_advance_mm = [trajectory, along](double t) { return along * trajectory.displacement_mm(t); };
  } else {
    PROSTASIM_CHECK(n.axis && n.tip_start_mm, pipeline::InputError,
                    "needle: without the guide, needle.axis and needle.tip_start_mm are required");
    a.axis = n.axis->normalized();
    a.base_mm = *n.tip_start_mm - n.length_mm * a.axis;
  }
  return a;
}

SimulationResult run_simulation(const ScenarioModel& model, const ScenarioSettings& given_settings,
                                const std::vector<contact::MarkerDefinition>& marker_definitions,
                                const SimulationOptions& options) {
  pipeline::Stopwatch total;
  // The pose on this model (a no-op when the caller resolved it already).
  ScenarioSettings settings = given_settings;
  resolve_scenario_pose(model, settings, false);
  SimulationResult result;
  nlohmann::json warnings = nlohmann::json::array();

  // Body and tissue backend.
  pipeline::Stopwatch setup;
  ScenarioModel const* m = &model;
  fem::ElasticBodyOptions body_options;
  body_options.formulation = settings.formulation.value_or(model.formulation);
  body_options.volumetric = model.volumetric;
  fem::ElasticBody body(model.mesh, model.materials, model.rigid_organs, body_options);
  body.set_node_springs(model.springs);
  const char* eager_env = std::getenv("PROSTASIM_EAGER_RESPONSES");
  const bool eager = options.eager_responses || (eager_env && std::strcmp(eager_env, "1") == 0);
  auto tissue = make_backend(body, *m, settings, eager);
  const double body_s = setup.seconds();

  // Markers and actors.
  result.markers = contact::embed_markers(model.mesh, marker_definitions, settings.marker_projection_tolerance_mm,
                                 "markers");
  std::vector<int> marker_nodes;
  for (const auto& em : result.markers) {
    marker_nodes.insert(marker_nodes.end(), em.point.nodes.begin(), em.point.nodes.end());
    if (em.point.projection_distance_mm > 0.0)
      warnings.push_back(fmt::format("marker {} lies {:.3f} mm outside the mesh: projected onto tetrahedron {}",
                                     em.marker.id, em.point.projection_distance_mm, em.point.tet));
  }
  std::vector<std::unique_ptr<ScenarioActor>> owned;
  GuideActor* guide = nullptr;
  const contact::GuideTrajectory trajectory = make_guide_trajectory(settings);
  if (settings.guide.enabled) {
    result.guide = place_guide(model, settings.guide);
    auto actor = std::make_unique<GuideActor>(result.guide.geometry, result.guide.travel_direction,
                                              trajectory, result.guide.surface, settings.guide.contact);
    guide = actor.get();
    owned.push_back(std::move(actor));
  }
  NeedleActor* needle = nullptr;
  double needle_end_s = 0.0;
  nlohmann::json needle_pose = nlohmann::json::object();
  if (settings.needle.enabled) {
    const NeedleScenarioSettings& n = settings.needle;
    const NeedleActorSettings a = needle_actor_settings(settings, guide ? &result.guide : nullptr, trajectory);
    if (settings.guide.pose_report.is_object() && settings.guide.pose_report.contains("needle"))
      needle_pose = settings.guide.pose_report["needle"];
    else
      needle_pose["source"] = "needle.tip_start_mm and needle.axis of the scenario";
    needle_pose["base_mm"] = vec(a.base_mm);
    needle_pose["axis"] = vec(a.axis.normalized());
    needle_pose["tip_start_mm"] = vec(a.base_mm + n.length_mm * a.axis.normalized());
    auto actor = std::make_unique<NeedleActor>(a, model.mesh);
    needle = actor.get();
    needle_end_s = n.start_time_s + (needle->gap_mm() + n.depth_mm) / n.speed_mm_s;
    owned.push_back(std::move(actor));
  }
  std::vector<ScenarioActor*> actors;
  for (auto& a : owned) actors.push_back(a.get());
  const double actors_s = setup.seconds() - body_s;
  ScenarioRunner runner(*tissue, actors, settings.gauss_seidel, settings.constraint_rounds);
  runner.initialize(marker_nodes);
  const double setup_s = setup.seconds();

  auto record_markers = [&]() {
    std::vector<Eigen::Vector3d> d;
    for (const auto& em : result.markers) {
      Eigen::Vector3d u = Eigen::Vector3d::Zero();
      for (int a = 0; a < 4; ++a) u += em.point.weights[a] * tissue->displacement(em.point.nodes[a]);
      d.push_back(u);
    }
    result.time_s.push_back(tissue->time_s());
    result.marker_displacement_mm.push_back(std::move(d));
  };

  std::unique_ptr<fem::VtuSeries> series;
  const bool write = !options.out_dir.empty();
  if (write) {
    std::filesystem::create_directories(options.out_dir);
    if (settings.vtu_every > 0) series = std::make_unique<fem::VtuSeries>(options.out_dir, "fields", model.mesh);
  }
  auto write_field = [&]() {
    if (series) series->add(tissue->time_s(), tissue->full_displacement());
  };

  // Steps.
  record_markers();
  write_field();
  // Until the guide's trajectory and the insertion have ended (as before without a needle).
  const double guide_end_s = settings.guide.enabled || !needle ? trajectory.end_time_s() : 0.0;
  const int steps = settings.step_count(std::max(guide_end_s, needle_end_s));
  std::vector<std::vector<Eigen::Vector3d>> needle_shapes;
  std::vector<double> needle_times;
  auto record_needle = [&]() {
    if (!needle) return;
    needle_shapes.push_back(needle->needle().positions());
    needle_times.push_back(tissue->time_s());
  };
  record_needle();
  pipeline::Stopwatch stepping;
  for (int k = 1; k <= steps; ++k) {
    StepRecord r = runner.step();
    record_markers();
    if (series && (k % settings.vtu_every == 0 || k == steps)) write_field();
    record_needle();
    if (options.on_step) options.on_step(r);
    result.steps.push_back(std::move(r));
  }
  const double stepping_s = stepping.seconds() - (series ? series->seconds_writing() : 0.0);
  result.run = runner.summary();
  result.tissue_timings = tissue->timings();
  result.final_displacement_mm = tissue->full_displacement();
  if (result.run.unconverged_steps > 0)
    warnings.push_back(fmt::format(
        "Gauss-Seidel did not reach {} mm in {} of {} steps (first at step {}, worst violation {:.3e} mm)",
        settings.gauss_seidel.tolerance, result.run.unconverged_steps, result.run.steps,
        result.run.first_unconverged_step, result.run.worst_gs_residual_mm));

  // Summary.
  nlohmann::json& s = result.summary;
  s["scenario"] = settings.name;
  s["mode"] = tissue->name();
  s["formulation"] = to_string(body.formulation());
  // Each soft organ's law: its own (model.json "law") or the formulation above.
  nlohmann::json organ_laws = nlohmann::json::object();
  for (const auto& [organ, material] : model.materials) {
    const auto name = model.mesh.organ_names.find(organ);
    organ_laws[name != model.mesh.organ_names.end() ? name->second : std::to_string(organ)] =
        to_string(material.law.value_or(body.formulation()));
  }
  s["organ_laws"] = organ_laws;
  // The volumetric strain of the linear law, per element or nodal-averaged (the key only when
  // nodal_average: a default run's summary keeps its keys).
  if (body.volumetric() != fem::VolumetricStrain::element) s["volumetric"] = to_string(body.volumetric());
  s["model"] = model.source;
  s["nodes"] = model.mesh.nodes.size();
  s["tetrahedra"] = model.mesh.tets.size();
  s["fixed_nodes"] = model.fixed_nodes.size();
  s["steps"] = steps;
  s["time_step_s"] = settings.time_step_s;
  s["end_time_s"] = tissue->time_s();
  const TissueTimings& tt = result.tissue_timings;
  const double per_step = steps > 0 ? 1.0 / steps : 0.0;
  s["timings"] = {
      {"total_s", 0.0},
      {"setup_s", setup_s},
      {"setup_body_s", body_s},
      {"setup_actors_s", actors_s},
      {"initialize_s", tt.initialize_s},
      {"stepping_s", stepping_s},
      {"steps_per_s", stepping_s > 0 ? steps / stepping_s : 0.0},
      {"solve_s", result.run.solve_s},
      {"constraint_resolution_s", result.run.constraint_s},
      {"per_step_solve_ms", 1e3 * result.run.solve_s * per_step},
      {"per_step_constraint_ms", 1e3 * result.run.constraint_s * per_step},
      {"gauss_seidel_s", result.run.gauss_seidel_s},
      {"response_back_solves_s", tt.response_s},
      {"response_columns", tt.response_columns},
      {"eager_responses", eager},
      {"compliance_s", tt.compliance_s},
      {"correction_s", tt.correct_s},
      {"newton_iterations", tt.newton_iterations},
      {"max_step_newton_iterations", tt.max_step_newton_iterations},
      {"worst_newton_residual", tt.worst_newton_residual},
      {"extra_constraint_rounds", tt.extra_constraint_rounds},
      {"field_output_s", series ? series->seconds_writing() : 0.0},
      {"peak_memory_mib", 0.0}};
  if (const auto* c = dynamic_cast<const CondensedTissue*>(tissue.get()))
    s["condensed"] = {{"loaded_nodes", c->condensed_nodes()},
                      {"tracked_nodes", c->tracked_nodes()},
                      {"response_mib", c->condensed_bytes() / 1048576.0},
                      {"factorisations", c->factorisations()}};
  s["gauss_seidel"] = {{"tolerance_mm", settings.gauss_seidel.tolerance},
                       {"max_iterations", settings.gauss_seidel.max_iterations},
                       {"unconverged_steps", result.run.unconverged_steps},
                       {"first_unconverged_step", result.run.first_unconverged_step},
                       {"worst_residual_mm", result.run.worst_gs_residual_mm},
                       {"max_iterations_used", result.run.max_gs_iterations},
                       {"max_rows", result.run.max_rows}};
  nlohmann::json final_markers = nlohmann::json::array();
  for (std::size_t i = 0; i < result.markers.size(); ++i) {
    const Eigen::Vector3d d = result.marker_displacement_mm.back()[i];
    final_markers.push_back({{"marker", result.markers[i].marker.id},
                             {"reference_mm", vec(result.markers[i].marker.position_mm)},
                             {"displacement_mm", vec(d)},
                             {"magnitude_mm", d.norm()},
                             {"tetrahedron", result.markers[i].point.tet},
                             {"projection_distance_mm", result.markers[i].point.projection_distance_mm}});
  }
  s["final_markers"] = final_markers;
  if (guide && trajectory.max_abs_displacement_mm() > 0.0 && guide->summary()["peak_contact_force_mN"].get<double>() <= 0.0)
    warnings.push_back(fmt::format("the guide moved {} mm and never pressed the tissue (0 contacts in every step): "
                                   "check its pose ({})",
                                   trajectory.max_abs_displacement_mm(),
                                   settings.guide.pose_report.value("description", std::string("as given"))));
  if (guide) {
    nlohmann::json g = guide->summary();
    g["radius_mm"] = result.guide.geometry.radius_mm;
    g["length_mm"] = result.guide.geometry.length_mm;
    g["initial_tip_mm"] = vec(result.guide.geometry.tip_mm);
    g["axis"] = vec(result.guide.geometry.axis);
    g["travel_direction"] = vec(result.guide.travel_direction);
    g["placement_shift_mm"] = result.guide.shift_mm;
    g["pose"] = settings.guide.pose_report;
    g["max_penetration_mm"] = guide->max_penetration_mm();
    s["guide"] = g;
    s["max_penetration_mm"] = guide->max_penetration_mm();
  }
  if (needle) {
    result.needle_trajectory = needle->trajectory();
    s["needle"] = needle->summary();
    s["needle"]["pose"] = needle_pose;
  }
  s["settings"] = to_json(settings);
  s["provenance"] = options.provenance;

  if (write) {
    write_markers_csv(options.out_dir / "markers.csv", result.time_s, result.markers,
                      result.marker_displacement_mm);
    write_force_csv(options.out_dir / "force.csv", result.steps, guide ? 0 : -1);
    if (needle) {
      write_tip_csv(options.out_dir / "tip.csv", needle->trajectory());
      write_needle_csv(options.out_dir / "needle.csv", needle_times, needle_shapes);
      s["outputs_needle"] = {{"tip", "tip.csv"}, {"shape", "needle.csv"}};
    }
    s["outputs"] = {{"markers", "markers.csv"}, {"force", "force.csv"},
                    {"fields", series ? nlohmann::json("fields.pvd") : nlohmann::json()},
                    {"vtu_files", series ? series->size() : 0}};
  }
  s["warnings"] = warnings;
  result.total_s = total.seconds();
  s["timings"]["total_s"] = result.total_s;
  s["timings"]["peak_memory_mib"] = pipeline::peak_memory_mib();
  if (write) pipeline::write_json_atomic(options.out_dir / "summary.json", s);
  return result;
}

}  // namespace prostasim::scenario
