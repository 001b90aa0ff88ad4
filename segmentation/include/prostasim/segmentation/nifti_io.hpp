#pragma once
// NIfTI-1 / NIfTI-2 reading and writing through nifticlib (nifti2_io), .nii and .nii.gz.
// World frame: sform when sform_code > 0, else qform when qform_code > 0, else the voxel sizes
// (NIfTI "method 1": x = pixdim[1] * i, ..., no offset). Spatial units other than mm (metres,
// microns) are converted to mm.
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>

#include "prostasim/segmentation/volume.hpp"

namespace prostasim::segmentation {

struct NiftiReadLimits {
  // Refuse volumes larger than this many voxels (a memory cap; 512^3 by default).
  std::int64_t max_voxels = std::int64_t{512} * 512 * 512;
};

enum class NiftiVersion { nifti1, nifti2 };

// What the header says, before any voxel is read (used for reports and by tests).
struct NiftiHeaderInfo {
  NiftiVersion version = NiftiVersion::nifti1;
  int datatype = 0;                        // nifticlib DT_* code
  std::string datatype_name;               // "UINT8", "INT16", ...
  std::array<std::int64_t, 7> dims{};      // dim[1..7] (1 where unused)
  int ndim = 0;                            // dim[0]
  int sform_code = 0;
  int qform_code = 0;
  int intent_code = 0;
  std::string frame_source;                // "sform", "qform" or "pixdim"
  ImageGeometry geometry;                  // the 3-D frame the readers use
};

// Reads and validates the header only: missing / non-NIfTI / CIFTI / more than 3 spatial
// dimensions / overflowing dimensions all throw InputError naming the file. Several volumes in
// dim[4] are reported, not refused (the image readers refuse them).
NiftiHeaderInfo read_nifti_header(const std::filesystem::path& path,
                                  const NiftiReadLimits& limits = {});

// Label maps: any integer datatype, either byte order; a float file is accepted only when every
// value is an exact integer. Throws InputError naming the file and the problem.
LabelImage read_label_image(const std::filesystem::path& path, const NiftiReadLimits& limits = {});
IntensityImage read_intensity_image(const std::filesystem::path& path,
                                    const NiftiReadLimits& limits = {});

// Atomic writes (temp + rename). .nii.gz compresses. Labels are written as int16 when they fit
// (int32 otherwise). Both sform and qform are written (code 1, scanner anatomical); the sform
// carries the affine exactly (in float32 for NIfTI-1, float64 for NIfTI-2), the qform its
// nearest rigid-plus-scaling approximation.
void write_label_image(const std::filesystem::path& path, const LabelImage& image,
                       NiftiVersion version = NiftiVersion::nifti1);
void write_intensity_image(const std::filesystem::path& path, const IntensityImage& image,
                           NiftiVersion version = NiftiVersion::nifti1);

}  // namespace prostasim::segmentation
