#pragma once
// Measurements for 3D Slicer: the measured markers (at the start and at the end) and the
// measured needle-tip trajectory as .mrk.json (scenario/slicer_output.hpp), read with the one
// reader of each exchange file (comparison.hpp), so what Slicer shows is what the diagnosis reads.
#include <filesystem>

namespace prostasim::diagnosis {

// markers_csv: time_s, marker, x_mm, y_mm, z_mm, dx_mm, dy_mm, dz_mm (positions required).
void write_measured_marker_markups(const std::filesystem::path& markers_csv, const std::filesystem::path& out);
// tip_csv: time_s, depth_mm, x_mm, y_mm, z_mm.
void write_measured_tip_markups(const std::filesystem::path& tip_csv, const std::filesystem::path& out);

}  // namespace prostasim::diagnosis
