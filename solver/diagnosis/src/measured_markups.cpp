#include "prostasim/diagnosis/measured_markups.hpp"

#include <map>
#include <vector>

#include <fmt/format.h>

#include "prostasim/diagnosis/comparison.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/scenario/slicer_output.hpp"

namespace prostasim::diagnosis {

void write_measured_marker_markups(const std::filesystem::path& markers_csv, const std::filesystem::path& out) {
  std::map<int, MarkerRow> first, last;  // rows are time-ordered per marker
  for (const MarkerRow& row : read_marker_rows(markers_csv, true)) {
    PROSTASIM_CHECK(row.position_mm.has_value(), pipeline::InputError,
                    fmt::format("{}: no x_mm, y_mm, z_mm: the markers' positions are needed for Slicer",
                                markers_csv.string()));
    first.emplace(row.marker, row);
    last[row.marker] = row;
  }
  std::vector<int> ids;
  std::vector<Eigen::Vector3d> start, end;
  for (const auto& [id, row] : first) {
    ids.push_back(id);
    start.push_back(*row.position_mm - row.displacement_mm);
    end.push_back(*last.at(id).position_mm);
  }
  scenario::write_marker_markups(out, "measured", ids, start, end);
}

void write_measured_tip_markups(const std::filesystem::path& tip_csv, const std::filesystem::path& out) {
  std::vector<Eigen::Vector3d> tip;
  for (const TipRow& row : read_tip_rows(tip_csv, true)) tip.push_back(row.position_mm);
  scenario::write_tip_markups(out, "measured", tip);
}

}  // namespace prostasim::diagnosis
