#pragma once
// One entry point for a user's label map, whatever wrote it: NIfTI (.nii, .nii.gz, .hdr),
// NRRD (.nrrd, .nhdr) and 3D Slicer segmentations (.seg.nrrd, or any NRRD whose header holds
// Segment<N>_ fields), each returned as the same LabelImage (RAS mm world frame).
//
// Label tables come in two forms (data/label_tables/):
//   label,organ     label values to organ names (NIfTI and plain NRRD label maps)
//   segment,organ   segment names to organ names (3D Slicer segmentations): the Slicer user
//                   writes the names they see in the Segment Editor, never a label number.
// Segment names match case-insensitively, with runs of spaces, '_' and '-' treated as one.
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "prostasim/segmentation/nrrd_io.hpp"
#include "prostasim/segmentation/organ_table.hpp"
#include "prostasim/segmentation/volume.hpp"

namespace prostasim::segmentation {

enum class LabelFileFormat { nifti, nrrd, slicer_segmentation };

// By content where names are ambiguous: a .nrrd/.nhdr with Segment<N>_ fields is a Slicer
// segmentation. InputError naming the file for a missing file or an extension no reader takes.
LabelFileFormat label_file_format(const std::filesystem::path& path);
std::string to_string(LabelFileFormat format);

// The label map as every stage reads it. For a Slicer segmentation, segment N has value N + 1.
LabelImage read_label_volume(const std::filesystem::path& path);

// Segments of a Slicer segmentation from its header, in file order, voxel counts 0 (empty for
// other formats).
std::vector<SlicerSegment> segments_of(const std::filesystem::path& labels_path);

// The mapping from read_label_volume's values to organ names:
// - no table: a Slicer segmentation's segments map by name onto organs of the organ table
//   ("Rectal wall" -> rectal_wall); other formats' values are canonical organ ids;
// - a label,organ table: as written (refused for a Slicer segmentation, whose numbering is the
//   reader's, with the segment names listed);
// - a segment,organ table: names resolved to the segments' values. A table name that is not a
//   segment of the file is left out (one table may serve several files) unless no name
//   matches; a segment missing from the table is refused unless ignore_unmapped.
// Throws InputError naming the table, the segment names and the setting to change.
LabelMapping label_mapping_for(const std::filesystem::path& labels_path,
                               const std::filesystem::path& label_table_path,
                               const OrganTable& organs, bool ignore_unmapped);

// For reports: the format, and for NRRD the space and frame source; for a Slicer segmentation
// every segment (name, layer, label value, value in the flattened map, voxels, voxels lost to
// later overlapping segments) and the overlapping voxels.
nlohmann::json describe_label_source(const std::filesystem::path& labels_path);

// A user's label map read (read_label_volume), its values mapped to organs (label_mapping_for)
// and brought to the canonical ids of `organs` (map_to_canonical); `report` gains `mapping` and
// `source` (describe_label_source) for segmentation.json. `organs_path` names the organ table in
// messages when there is no label table.
LabelImage read_canonical_labels(const std::filesystem::path& labels_path,
                                 const std::filesystem::path& label_table_path,
                                 const OrganTable& organs, const std::filesystem::path& organs_path,
                                 bool ignore_unmapped, nlohmann::json& report);

// "Right  Lung" -> "right lung": how segment names are compared.
std::string normalized_segment_name(const std::string& name);

}  // namespace prostasim::segmentation
