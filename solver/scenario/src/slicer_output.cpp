#include "prostasim/scenario/slicer_output.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/slicer_markups.hpp"
#include "prostasim/segmentation/slicer_scene.hpp"

namespace fs = std::filesystem;

namespace prostasim::scenario {

void write_marker_markups(const fs::path& path, const std::string& what, const std::vector<int>& ids,
                          const std::vector<Eigen::Vector3d>& start_mm, const std::vector<Eigen::Vector3d>& end_mm) {
  PROSTASIM_CHECK(ids.size() == start_mm.size() && ids.size() == end_mm.size(), pipeline::InternalError,
                  "marker ids and positions differ in number");
  std::vector<std::string> labels;
  for (int id : ids) labels.push_back(fmt::format("marker {}", id));
  segmentation::Markup start = segmentation::point_list("markers at start", labels, start_mm);
  start.color = {0.6, 0.6, 0.6};
  segmentation::Markup end = segmentation::point_list(fmt::format("markers at end ({})", what), labels, end_mm);
  end.color = what == "measured" ? std::array<double, 3>{0.2, 0.8, 0.2} : std::array<double, 3>{1.0, 0.4, 0.1};
  segmentation::write_slicer_markups(path, {start, end});
}

void write_tip_markups(const fs::path& path, const std::string& what, const std::vector<Eigen::Vector3d>& tip_mm) {
  segmentation::Markup curve = segmentation::open_curve(fmt::format("needle tip ({})", what), tip_mm);
  curve.color = what == "measured" ? std::array<double, 3>{0.2, 0.8, 0.2} : std::array<double, 3>{1.0, 0.9, 0.1};
  segmentation::write_slicer_markups(path, {curve});
}

void write_guide_markups(const fs::path& path, const GuidePlacement& guide, double travel_mm) {
  const contact::GuideGeometry& g = guide.geometry;
  segmentation::Markup axis = segmentation::line_segment("guide axis", g.base_mm(), g.tip_mm);
  axis.color = {0.3, 0.5, 1.0};
  segmentation::Markup travel =
      segmentation::line_segment("guide travel", g.tip_centre_mm(), g.tip_centre_mm() + std::max(travel_mm, 1.0) * guide.travel_direction);
  travel.color = {0.1, 0.9, 0.9};
  segmentation::write_slicer_markups(path, {axis, travel});
}

std::vector<std::string> write_run_slicer_files(const fs::path& out_dir, const SimulationResult& result,
                                                const ScenarioSettings& settings,
                                                const std::optional<SceneLabels>& labels) {
  std::vector<std::string> written;
  segmentation::SlicerScene scene;
  if (!result.markers.empty() && !result.marker_displacement_mm.empty()) {
    std::vector<int> ids;
    std::vector<Eigen::Vector3d> start, end;
    for (std::size_t i = 0; i < result.markers.size(); ++i) {
      ids.push_back(result.markers[i].marker.id);
      start.push_back(result.markers[i].marker.position_mm);
      end.push_back(result.markers[i].marker.position_mm + result.marker_displacement_mm.back()[i]);
    }
    write_marker_markups(out_dir / "markers.mrk.json", "simulated", ids, start, end);
    written.push_back("markers.mrk.json");
    scene.markups.push_back({"markers", "markers.mrk.json", segmentation::MarkupType::fiducial});
  }
  if (settings.guide.enabled) {
    write_guide_markups(out_dir / "guide.mrk.json", result.guide,
                        make_guide_trajectory(settings).max_abs_displacement_mm());
    written.push_back("guide.mrk.json");
    scene.markups.push_back({"guide", "guide.mrk.json", segmentation::MarkupType::line});
  }
  if (!result.needle_trajectory.empty()) {
    std::vector<Eigen::Vector3d> tip;
    for (const auto& v : result.needle_trajectory) tip.push_back(v.tip_mm);
    write_tip_markups(out_dir / "tip.mrk.json", "simulated", tip);
    written.push_back("tip.mrk.json");
    scene.markups.push_back({"needle tip", "tip.mrk.json", segmentation::MarkupType::curve});
  }
  if (labels) {
    segmentation::SceneLabelMap map;
    map.file = fs::absolute(labels->labels);  // stored relative to the scene
    for (const segmentation::Organ& organ : labels->organs.organs()) map.colors.push_back({organ.id, organ.name, segmentation::organ_color(organ.name)});
    scene.label_map = map;
  }
  // The field series of this run, in file-name (= time) order. Paths relative to the scene.
  const fs::path fields = out_dir / "fields";
  if (fs::is_directory(fields)) {
    segmentation::SceneMeshSeries series;
    series.name = settings.name + " displacement";
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(fields))
      if (entry.path().extension() == ".vtu") files.push_back(entry.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) series.frames.push_back({f.stem().string(), fs::path("fields") / f.filename()});
    if (!series.frames.empty()) scene.mesh_series.push_back(series);
  }
  segmentation::write_slicer_scene(out_dir / "scene.mrml", scene);
  written.push_back("scene.mrml");
  if (labels) written.push_back("scene_labels.ctbl");
  return written;
}

}  // namespace prostasim::scenario
