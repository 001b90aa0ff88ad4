#pragma once
// What segmentation.json says about a cleaned label map, and the lines the segment stage prints.
#include <string>

#include <nlohmann/json.hpp>

#include "prostasim/segmentation/label_cleaning.hpp"
#include "prostasim/segmentation/organ_table.hpp"
#include "prostasim/segmentation/volume.hpp"

namespace prostasim::segmentation {

// The clean map's part of segmentation.json: `organs` (per organ the summary of
// summarize_organs, Dice with `truth` when given, and that organ's cleaning figures),
// `absent_organs`, `cleaning` (the totals), `voxel_to_world` (3 x 4, mm) and `dims`.
nlohmann::json clean_label_report(const LabelImage& clean, const OrganTable& organs,
                                  const CleaningReport& cleaning, const LabelImage* truth);

// The organs of `organs` with at least one voxel in `image`, in table order.
OrganTable organs_present(const LabelImage& image, const OrganTable& organs);

// One line per organ of a clean_label_report (voxels, mm3, components dropped, Dice) and a
// line naming the absent organs.
std::string organ_summary_text(const nlohmann::json& clean_report);

}  // namespace prostasim::segmentation
