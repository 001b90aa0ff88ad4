#pragma once
// 3D Slicer markups files (.mrk.json, markups schema 1.0.3): markers, the needle tip trajectory,
// targets and a guide pose, written for Slicer and read back (a user's entry point and direction).
//
// In memory every position is RAS mm (the project's world frame). A file states its frame in
// "coordinateSystem": "LPS" (what Slicer writes by default; x and y negated) or "RAS"; we write
// LPS unless asked otherwise, and read either. Positions in "um" are converted to mm.
#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace prostasim::segmentation {

// The markups types of schema 1.0.3 ("Fiducial" is a point list).
enum class MarkupType { fiducial, line, angle, curve, closed_curve, plane, roi };
enum class MarkupsFrame { lps, ras };

struct MarkupControlPoint {
  std::string label;
  std::string description;
  Eigen::Vector3d position_ras_mm = Eigen::Vector3d::Zero();
  bool defined = true;  // positionStatus "defined"; an undefined point has no position
};

struct Markup {
  MarkupType type = MarkupType::fiducial;
  std::string name;
  std::vector<MarkupControlPoint> points;
  std::array<double, 3> color{1.0, 0.5, 0.5};  // RGB in [0, 1]
  bool locked = true;                          // results are not for editing
};

// The URL Slicer writes and checks for this schema version.
extern const char* const kMarkupsSchemaUrl;

std::string to_string(MarkupType type);
// RAS <-> LPS: x and y negated (its own inverse).
Eigen::Vector3d lps_from_ras(const Eigen::Vector3d& ras);

nlohmann::json markups_json(const std::vector<Markup>& markups, MarkupsFrame frame = MarkupsFrame::lps);
// Atomic write. UsageError for an empty list, InternalError for non-finite positions.
void write_slicer_markups(const std::filesystem::path& path, const std::vector<Markup>& markups,
                          MarkupsFrame frame = MarkupsFrame::lps);

// Reads every markup of a .mrk.json. InputError naming the file and the markup/point for
// malformed JSON, a missing "@schema" or "markups", an unknown type, coordinateSystem or unit,
// a defined point without three finite numbers in "position".
std::vector<Markup> read_slicer_markups(const std::filesystem::path& path);
std::vector<Markup> markups_from_json(const nlohmann::json& document, const std::string& source);

// Builders for what the stages export.
Markup point_list(const std::string& name, const std::vector<std::string>& labels,
                  const std::vector<Eigen::Vector3d>& positions_ras_mm);
Markup open_curve(const std::string& name, const std::vector<Eigen::Vector3d>& positions_ras_mm);
Markup line_segment(const std::string& name, const Eigen::Vector3d& start_ras_mm,
                    const Eigen::Vector3d& end_ras_mm);

// An entry point and a unit direction from a user's markups file: the first Line markup (start
// -> end), or else the first point list with exactly two defined points (first = entry).
struct EntryAndDirection {
  Eigen::Vector3d entry_ras_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitY();  // unit length
  std::string source;  // "file: markup name"
};
EntryAndDirection read_entry_and_direction(const std::filesystem::path& path);

}  // namespace prostasim::segmentation
