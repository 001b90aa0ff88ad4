#pragma once
// NRRD label maps and 3D Slicer segmentations (.seg.nrrd) read through teem, the reference NRRD
// library.
//
// World frame: NRRD's "space origin" is the centre of the first sample and "space directions" the
// step per index, in the frame the "space" field names. They are converted to the project's RAS
// world: right-anterior-superior as is, left-posterior-superior (3D Slicer, DICOM, ITK) with x and
// y negated, left-anterior-superior with x negated. A file without a "space" field is read as ITK
// and 3D Slicer read it: "spacings" (and cell-centred "axis mins" when present) in LPS. Spaces
// without a patient orientation (scanner-xyz, 3D-right-handed, ..., the time spaces) are refused.
//
// A .seg.nrrd holds segments in one layer (3-D, voxel value = the segment's label value) or in
// several (4-D, first axis of kind "list" = the layer): segment N is Segment<N>_Layer and
// Segment<N>_LabelValue, named by Segment<N>_Name. The reader flattens the layers to one label
// map in which segment N has the value N + 1. Where segments overlap, the one listed last in the
// file (highest N) wins, and the overlap is counted per segment.
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "prostasim/segmentation/volume.hpp"

namespace prostasim::segmentation {

struct NrrdReadLimits {
  // Refuse volumes larger than this many voxels, layers included (a memory cap; 512^3).
  std::int64_t max_voxels = std::int64_t{512} * 512 * 512;
};

// What the header says, before any voxel is read.
struct NrrdHeaderInfo {
  std::string type_name;                    // teem's name: "unsigned char", "short", ...
  std::string encoding;                     // "raw", "gzip", "bzip2", "ascii", "hex"
  std::string space;                        // "left-posterior-superior", ... or "" (none)
  std::string frame_source;                 // how the world frame was found (for reports)
  int dimension = 0;                        // NRRD "dimension"
  std::vector<std::int64_t> sizes;          // every axis, fastest first
  std::int64_t layer_count = 1;             // size of the non-spatial axis of a 4-D file
  bool is_slicer_segmentation = false;      // the header has Segment<N>_ fields
  ImageGeometry geometry;                   // the 3-D frame, RAS mm
};

// One segment of a 3D Slicer segmentation.
struct SlicerSegment {
  int index = 0;                   // N of the Segment<N>_ fields, in file order
  std::string id;                  // Segment<N>_ID
  std::string name;                // Segment<N>_Name
  int layer = 0;                   // Segment<N>_Layer (its own layer in files that lack it)
  int label_value = 1;             // Segment<N>_LabelValue in its layer (1 in files that lack it)
  int flattened_label = 0;         // its value in the flattened label map: index + 1
  std::array<double, 3> color{0.5, 0.5, 0.5};  // Segment<N>_Color, RGB in [0, 1]
  std::int64_t voxel_count = 0;    // voxels of the segment in the file
  std::int64_t voxels_overridden = 0;  // of those, taken by a later overlapping segment
};

struct SlicerSegmentation {
  LabelImage labels;                     // flattened: 0 outside every segment, N + 1 in segment N
  std::vector<SlicerSegment> segments;   // in file order
  NrrdHeaderInfo header;
  std::int64_t overlap_voxel_count = 0;  // voxels inside two or more segments
};

// Reads and validates the header only (teem, data skipped). Throws InputError naming the file
// for a missing file, a file that is not NRRD, a malformed header, an unknown or unoriented
// space, more than one non-spatial axis, sizes beyond the memory cap.
NrrdHeaderInfo read_nrrd_header(const std::filesystem::path& path,
                                const NrrdReadLimits& limits = {});

// A plain NRRD label map (.nrrd, .nhdr): one 3-D volume of integer values (float only when every
// value is an exact integer); voxel values kept as stored. A 4-D file is refused unless it has
// a single layer.
LabelImage read_nrrd_label_image(const std::filesystem::path& path,
                                 const NrrdReadLimits& limits = {});

// A 3D Slicer segmentation, 3-D or 4-D layered, flattened as described above. Refuses files
// without segments, segments whose layer does not exist, two segments with one (layer, value),
// and voxel values that no segment claims.
SlicerSegmentation read_slicer_segmentation(const std::filesystem::path& path,
                                            const NrrdReadLimits& limits = {});

// The segments from the header alone (voxel counts left 0), with the same checks and numbering.
std::vector<SlicerSegment> read_slicer_segment_list(const std::filesystem::path& path,
                                                    const NrrdReadLimits& limits = {});

}  // namespace prostasim::segmentation
