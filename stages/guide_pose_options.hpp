#pragma once
// The guide-pose and Slicer-scene options of prostasim-simulate (scenario/guide_pose.hpp and
// scenario/slicer_output.hpp do the work): where the guide goes when the scenario does not say,
// and the label map the run's scene.mrml shows.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "prostasim/pipeline/stage.hpp"
#include "prostasim/scenario/guide_pose.hpp"
#include "prostasim/scenario/scenario_config.hpp"
#include "prostasim/scenario/slicer_output.hpp"

namespace prostasim::stages {

struct GuidePoseOptions {
  std::string phantom;  // phantom.json: its rectal axis only compared with the pose used
  std::string pose, markups;
  std::vector<double> axis_point_mm, axis_direction, travel_direction;
  std::string scene_labels, scene_organs;

  // Overrides the scenario's guide pose with what the command line gives (UsageError on a conflict).
  void apply(scenario::ScenarioSettings& settings) const {
    if (!phantom.empty()) scenario::apply_phantom_geometry(settings, phantom);
    scenario::apply_guide_pose_options(settings.guide, pose, axis_point_mm, axis_direction, travel_direction, markups);
  }
  // The scene's label map and its colours (segment/organs.csv, else the bundled organ table).
  std::optional<scenario::SceneLabels> scene() const {
    if (scene_labels.empty()) return std::nullopt;
    const std::filesystem::path organs =
        scene_organs.empty() ? std::filesystem::path(pipeline::data_dir()) / "organs.csv" : std::filesystem::path(scene_organs);
    return scenario::SceneLabels{scene_labels, segmentation::OrganTable::read_csv(organs)};
  }
};

inline void add_guide_pose_options(CLI::App& app, GuidePoseOptions& o) {
  app.add_option("--phantom", o.phantom, "phantom.json: its rectal axis is compared with the guide pose used");
  app.add_option("--guide-pose", o.pose, "where the guide pose comes from (default: the scenario's)")
      ->check(CLI::IsMember({"anatomy", "scenario", "markups"}));
  app.add_option("--guide-axis-point-mm", o.axis_point_mm, "guide axis point x y z (mm, RAS); pose \"scenario\"")
      ->expected(3);
  app.add_option("--guide-axis-direction", o.axis_direction, "guide axis, base toward tip; pose \"scenario\"")
      ->expected(3);
  app.add_option("--guide-travel-direction", o.travel_direction, "guide travel, toward the prostate; pose \"scenario\"")
      ->expected(3);
  app.add_option("--guide-markups", o.markups,
                 "Slicer .mrk.json: a Line from the entry point along the insertion direction; pose \"markups\"");
  app.add_option("--scene-labels", o.scene_labels, "label map for scene.mrml (segment/labels_clean.nii.gz)");
  app.add_option("--scene-organs", o.scene_organs, "organ table colouring it (segment/organs.csv)");
}

}  // namespace prostasim::stages
