#include "prostasim/planning/planning_targets.hpp"

#include <algorithm>
#include <set>

#include <fmt/format.h>

#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/slicer_markups.hpp"

namespace prostasim::planning {

namespace {

bool is_markups(const std::filesystem::path& path) {
  const std::string name = path.filename().string();
  return name.size() >= 5 && name.compare(name.size() - 5, 5, ".json") == 0;
}

}  // namespace

std::vector<PlanningTarget> read_planning_targets(const std::filesystem::path& path) {
  std::vector<PlanningTarget> out;
  if (is_markups(path)) {
    const std::vector<segmentation::Markup> markups = segmentation::read_slicer_markups(path);
    // A file with a point list named "targets" (plan.mrk.json) gives that list only.
    const bool named = std::any_of(markups.begin(), markups.end(), [](const segmentation::Markup& m) {
      return m.type == segmentation::MarkupType::fiducial && m.name == "targets";
    });
    for (const segmentation::Markup& m : markups) {
      if (m.type != segmentation::MarkupType::fiducial || (named && m.name != "targets")) continue;
      for (std::size_t i = 0; i < m.points.size(); ++i) {
        const segmentation::MarkupControlPoint& p = m.points[i];
        if (!p.defined) continue;
        out.push_back({p.label.empty() ? fmt::format("{}-{}", m.name.empty() ? "target" : m.name, i + 1) : p.label,
                       p.position_ras_mm});
      }
    }
    PROSTASIM_CHECK(!out.empty(), pipeline::InputError,
                    fmt::format("{}: no defined control point in a point list (Fiducial) markup: no targets", path.string()));
  } else {
    const pipeline::CsvTable table = pipeline::CsvTable::read(path);
    table.require_columns({"target", "x_mm", "y_mm", "z_mm"});
    for (std::size_t r = 0; r < table.row_count(); ++r)
      out.push_back({table.text(r, "target"),
                     {table.number(r, "x_mm"), table.number(r, "y_mm"), table.number(r, "z_mm")}});
    PROSTASIM_CHECK(!out.empty(), pipeline::InputError, fmt::format("{}: the target list is empty", path.string()));
  }
  std::set<std::string> names;
  for (const auto& t : out)
    PROSTASIM_CHECK(names.insert(t.name).second, pipeline::InputError,
                    fmt::format("{}: target \"{}\" appears twice (names must be unique)", path.string(), t.name));
  return out;
}

contact::EmbeddedPoint embed_target(const scenario::ScenarioModel& model, const contact::TetLocator& locator,
                                    const PlanningTarget& target, const std::string& source) {
  const Eigen::Vector3d& x = target.position_ras_mm;
  const auto p = locator.locate(x, 0.0);
  if (!p) {
    const auto far = locator.locate(x, 1e6);
    throw pipeline::InputError(fmt::format("{}: target \"{}\" at ({:.3f}, {:.3f}, {:.3f}) mm RAS lies outside the mesh{} "
                                 "(a wrong coordinate system? targets are RAS; markups files say theirs)",
                                 source, target.name, x.x(), x.y(), x.z(),
                                 far ? fmt::format(", {:.2f} mm from the nearest tetrahedron", far->projection_distance_mm)
                                     : std::string()));
  }
  const int organ = model.mesh.tet_organ[p->tet];
  const bool rigid = std::find(model.rigid_organs.begin(), model.rigid_organs.end(), organ) != model.rigid_organs.end();
  if (rigid) {
    const auto name = model.mesh.organ_names.find(organ);
    throw pipeline::InputError(fmt::format("{}: target \"{}\" at ({:.3f}, {:.3f}, {:.3f}) mm RAS lies inside the rigid organ "
                                 "\"{}\": the needle cannot be planned into bone",
                                 source, target.name, x.x(), x.y(), x.z(),
                                 name != model.mesh.organ_names.end() ? name->second : std::to_string(organ)));
  }
  return *p;
}

}  // namespace prostasim::planning
