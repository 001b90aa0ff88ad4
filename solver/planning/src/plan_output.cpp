#include "prostasim/planning/plan_output.hpp"

#include <fmt/format.h>

#include "prostasim/fem/vtu_series.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/stage.hpp"

namespace fs = std::filesystem;

namespace prostasim::planning {

namespace {
nlohmann::json points_json(const std::vector<Eigen::Vector3d>& points) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& p : points) j.push_back({p.x(), p.y(), p.z()});
  return j;
}
}  // namespace

std::string file_stem(const std::string& name) {
  std::string out;
  for (char c : name) out += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  return out.empty() ? "target" : out;
}

std::vector<segmentation::Markup> plan_markups(const std::vector<PlanResult>& results) {
  std::vector<std::string> labels;
  std::vector<Eigen::Vector3d> targets, deformed, tips, entries;
  std::vector<std::string> run_labels;
  for (const auto& r : results) {
    labels.push_back(r.target.name);
    targets.push_back(r.target.position_ras_mm);
    if (r.outcome.steps == 0) continue;  // no insertion could be run for it
    run_labels.push_back(r.target.name);
    deformed.push_back(r.outcome.target_mm);
    tips.push_back(r.outcome.tip_mm);
    entries.push_back(r.outcome.entry_mm);
  }
  std::vector<segmentation::Markup> m{segmentation::point_list("targets", labels, targets), segmentation::point_list("deformed_targets", run_labels, deformed),
                        segmentation::point_list("planned_tips", run_labels, tips), segmentation::point_list("entries", run_labels, entries)};
  m[1].color = {0.2, 0.4, 1.0};
  m[2].color = {0.1, 0.8, 0.2};
  m[3].color = {0.9, 0.9, 0.2};
  for (const auto& r : results)
    if (r.outcome.path_mm.size() >= 2) m.push_back(segmentation::open_curve("path_" + r.target.name, r.outcome.path_mm));
  return m;
}

void write_polyline_vtu(const fs::path& path, const std::vector<Eigen::Vector3d>& points) {
  std::string text =
      "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
      "  <UnstructuredGrid>\n";
  const std::size_t n = points.size();
  text += fmt::format("    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n", n, n >= 2 ? 1 : 0);
  text += "      <Points>\n        <DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (const auto& p : points) text += fmt::format("          {:.9g} {:.9g} {:.9g}\n", p.x(), p.y(), p.z());
  text += "        </DataArray>\n      </Points>\n      <Cells>\n";
  text += "        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n         ";
  if (n >= 2)
    for (std::size_t i = 0; i < n; ++i) text += fmt::format(" {}", i);
  text += "\n        </DataArray>\n        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n";
  text += n >= 2 ? fmt::format("          {}\n", n) : std::string("\n");
  text += "        </DataArray>\n        <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n";
  text += n >= 2 ? "          4\n" : "\n";  // VTK_POLY_LINE
  text += "        </DataArray>\n      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n";
  pipeline::write_text_atomic(path, text);
}

void write_plan_outputs(const fs::path& out, PlanningForward& forward, const std::vector<PlanResult>& results,
                        nlohmann::json summary, const PlanOutputOptions& options) {
  fs::create_directories(out / "paths");
  nlohmann::json plans = nlohmann::json::array();
  nlohmann::json figure = {{"axis", {forward.frame().axis.x(), forward.frame().axis.y(), forward.frame().axis.z()}},
                           {"along", {forward.frame().along.x(), forward.frame().along.y(), forward.frame().along.z()}},
                           {"lateral",
                            {forward.frame().lateral.x(), forward.frame().lateral.y(), forward.frame().lateral.z()}},
                           {"targets", nlohmann::json::array()}};
  for (const auto& r : results) {
    const std::string stem = file_stem(r.target.name);
    nlohmann::json j = to_json(r);
    write_polyline_vtu(out / "paths" / (stem + "_planned.vtu"), r.outcome.path_mm);
    write_polyline_vtu(out / "paths" / (stem + "_straight.vtu"), r.straight_outcome.path_mm);
    j["files"] = {{"planned_path", "paths/" + stem + "_planned.vtu"}, {"straight_path", "paths/" + stem + "_straight.vtu"}};
    if (options.field_every_steps > 0 && r.outcome.steps > 0) {
      fem::VtuSeries series(out / "fields", stem, forward.model().mesh);
      const contact::EmbeddedPoint target =
          embed_target(forward.model(), forward.locator(), r.target, "targets");
      int step = 0;
      forward.run(r.plan, target, [&](double t, scenario::TissueBackend& tissue) {
        if (step++ % options.field_every_steps == 0) series.add(t, tissue.full_displacement());
      });
      j["files"]["field"] = "fields/" + stem + ".pvd";
    }
    plans.push_back(j);
    figure["targets"].push_back({{"name", r.target.name},
                                 {"status", r.status},
                                 {"target", {r.target.position_ras_mm.x(), r.target.position_ras_mm.y(), r.target.position_ras_mm.z()}},
                                 {"deformed", {r.outcome.target_mm.x(), r.outcome.target_mm.y(), r.outcome.target_mm.z()}},
                                 {"tip", {r.outcome.tip_mm.x(), r.outcome.tip_mm.y(), r.outcome.tip_mm.z()}},
                                 {"straight_tip", {r.straight_outcome.tip_mm.x(), r.straight_outcome.tip_mm.y(), r.straight_outcome.tip_mm.z()}},
                                 {"planned_path", points_json(r.outcome.path_mm)},
                                 {"straight_path", points_json(r.straight_outcome.path_mm)}});
  }
  segmentation::write_slicer_markups(out / "plan.mrk.json", plan_markups(results));
  summary["plans"] = plans;
  if (options.figures) {
    const fs::path staged = out / ".plan_for_plot.json";
    pipeline::write_json_atomic(staged, figure);
    pipeline::run_python_script("plots/plot_plan.py", {staged.string(), (out / "plan.png").string()});
    fs::remove(staged);
    summary["figures"] = {"plan.png"};
  }
  pipeline::write_json_atomic(out / "plan.json", summary);
}

}  // namespace prostasim::planning
