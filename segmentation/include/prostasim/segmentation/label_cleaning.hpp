#pragma once
// From a user's label map to a clean canonical one (prostasim-segment, label path):
// map label values to canonical organs, optionally resample, complete partial segmentations
// with surrounding tissue, keep each organ's largest component, keep only the body (the largest
// piece of the labelled foreground), fill holes and voids, close thin gaps. Every step reports what it changed, for segmentation.json.
#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "prostasim/segmentation/label_ops.hpp"
#include "prostasim/segmentation/organ_table.hpp"
#include "prostasim/segmentation/volume.hpp"

namespace prostasim::segmentation {

struct MappingReport {
  std::vector<int> labels_present;                   // non-zero label values found
  std::map<int, std::int64_t> unmapped_label_voxels;  // label value -> voxels (not in the table)
  std::int64_t mapped_voxels = 0;
};

// Maps label values through `mapping` to canonical ids of `organs`. Throws InputError (naming
// `label_map_name` and `table_name`) when the table names an organ the canonical table lacks,
// when no label of the table occurs in the map, or when labels outside the table occur and
// `ignore_unmapped` is false (they then become 0).
LabelImage map_to_canonical(const LabelImage& raw, const LabelMapping& mapping,
                            const OrganTable& organs, bool ignore_unmapped,
                            const std::string& label_map_name, const std::string& table_name,
                            MappingReport& report);

struct CleaningOptions {
  double margin_mm = 15.0;         // surrounding-tissue box around a partial segmentation
  bool complete_partial = true;    // add that box when the map has no surrounding tissue
  int closing_radius_voxels = 0;   // morphological closing per organ (0 = off)
  int smoothing_iterations = 0;    // majority filter passes (0 = off)
  int close_gap_voxels = 1;        // adipose layers this thin between organs are closed
};

struct OrganCleaning {
  int id = 0;
  std::string name;
  KeepLargestReport components;
  std::int64_t holes_filled = 0;
  std::int64_t closing_voxels = 0;
};

// Pieces of the labelled foreground (label != 0, face-connected) apart from the body (the piece
// with the most voxels), set to 0: nothing would hold them in a simulation.
struct DetachedPieces {
  std::int64_t count = 0;
  std::int64_t voxels = 0;
  double volume_mm3 = 0.0;
  std::vector<std::string> organs;  // organs with voxels in them, canonical table order
};

struct CleaningReport {
  std::vector<OrganCleaning> organs;       // one per organ present, canonical table order
  std::vector<std::string> absent_organs;    // absent from the cleaned map
  std::vector<std::string> absent_in_input;  // absent from the input (adipose may be added)
  bool completed_partial = false;          // a surrounding-tissue box was added
  std::array<std::int64_t, 3> box_first{}, box_last{};  // that box, in input voxel indices
  std::int64_t surrounding_voxels_added = 0;
  DetachedPieces detached;                 // foreground pieces apart from the body, removed
  std::int64_t lumen_voxels_kept = 0;      // 0-voxels enclosed in-plane by the rectal wall
  std::int64_t enclosed_void_voxels_filled = 0;
  std::int64_t thin_gap_voxels_closed = 0;
};

// Cleans a canonical label map (ids of `organs`, 0 outside). Returns the cleaned map, which may
// be re-framed (partial segmentations: cropped or padded to the margin box).
LabelImage clean_label_map(const LabelImage& canonical, const OrganTable& organs,
                           const CleaningOptions& options, CleaningReport& report);

// Per-organ summary for segmentation.json: voxel_count, volume_mm3, bounding_box_world_mm and,
// with `truth` (canonical ids, sampled at this image's voxel centres by world position), dice.
nlohmann::json summarize_organs(const LabelImage& image, const OrganTable& organs,
                                const LabelImage* truth);

// Nearest-voxel sampling of `source` at the voxel centres of `target` (world positions);
// voxels outside `source` get `outside`.
LabelImage sample_labels_onto(const LabelImage& source, const ImageGeometry& target,
                              std::int32_t outside);

nlohmann::json to_json(const CleaningReport& report);

// One line for stderr naming the detached pieces removed ("" when there were none).
std::string detached_pieces_warning(const CleaningReport& report);
nlohmann::json to_json(const MappingReport& report);

}  // namespace prostasim::segmentation
