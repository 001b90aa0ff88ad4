#pragma once
// What prostasim-plan writes (all atomic) into its output folder:
//   plan.json             every target's plan (insertion_planner.hpp's to_json) and the run's figures
//   plan.mrk.json         3D Slicer markups: targets, deformed targets, planned tips, entries (point
//                         lists) and each planned path (open curve), LPS like Slicer writes
//   paths/<target>_planned.vtu, paths/<target>_straight.vtu   the cut paths (VTK poly lines)
//   fields/<target>.pvd + fields/<target>/*.vtu               the tissue displacement of the planned
//                         insertion (rerun once with output)
//   plan.png              straight-line against planned paths, undeformed and deformed targets
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "prostasim/planning/insertion_planner.hpp"
#include "prostasim/segmentation/slicer_markups.hpp"

namespace prostasim::planning {

// The markups of plan.mrk.json.
std::vector<segmentation::Markup> plan_markups(const std::vector<PlanResult>& results);

// A VTK XML unstructured grid with one poly line through the points (atomic).
void write_polyline_vtu(const std::filesystem::path& path, const std::vector<Eigen::Vector3d>& points_mm);

// A file-name-safe form of a target name (letters, digits, '-', '_'; others become '_').
std::string file_stem(const std::string& target_name);

struct PlanOutputOptions {
  int field_every_steps = 10;  // 0: no fields
  bool figures = true;
};

// Writes everything above; `summary` goes into plan.json beside the per-target plans.
void write_plan_outputs(const std::filesystem::path& out_dir, PlanningForward& forward,
                        const std::vector<PlanResult>& results, nlohmann::json summary,
                        const PlanOutputOptions& options);

}  // namespace prostasim::planning
