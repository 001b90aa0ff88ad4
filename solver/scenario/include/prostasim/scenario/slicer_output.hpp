#pragma once
// A run's results for 3D Slicer, beside its CSV files (markups schema 1.0.3, LPS as Slicer
// writes by default, "coordinateSystem" stated; segmentation/slicer_markups.hpp):
//   markers.mrk.json  point lists "markers at start" and "markers at end (simulated)"
//   tip.mrk.json      the needle tip trajectory as an open curve (insertion)
//   guide.mrk.json    lines "guide axis" (base -> tip apex, at its placed start pose) and
//                     "guide travel" (tip centre -> where the trajectory takes it)
//   scene.mrml        a Slicer scene of the run: the case's label map (when given), the
//                     displacement field series (fields/*.vtu) and the markups above.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "prostasim/scenario/scenario_config.hpp"
#include "prostasim/scenario/scenario_simulation.hpp"
#include "prostasim/segmentation/organ_table.hpp"

namespace prostasim::scenario {

// Markers at their reference and at their displaced positions; ids as point labels.
void write_marker_markups(const std::filesystem::path& path, const std::string& what, const std::vector<int>& ids,
                          const std::vector<Eigen::Vector3d>& start_mm, const std::vector<Eigen::Vector3d>& end_mm);

// A tip trajectory (one point per sample, in time order) as an open curve.
void write_tip_markups(const std::filesystem::path& path, const std::string& what,
                       const std::vector<Eigen::Vector3d>& tip_mm);

// The guide's placed pose and its travel over the trajectory (max |displacement|).
void write_guide_markups(const std::filesystem::path& path, const GuidePlacement& guide, double travel_mm);

// The label map of the case for the scene: its file and the organ table that colours it.
struct SceneLabels {
  std::filesystem::path labels;
  segmentation::OrganTable organs;
};

// Writes markers.mrk.json, guide.mrk.json, tip.mrk.json (each when the run has them) and
// scene.mrml into out_dir; returns the file names written (relative to out_dir).
std::vector<std::string> write_run_slicer_files(const std::filesystem::path& out_dir, const SimulationResult& result,
                                                const ScenarioSettings& settings,
                                                const std::optional<SceneLabels>& labels);

}  // namespace prostasim::scenario
