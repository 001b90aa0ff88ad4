#pragma once
// NIfTI-1 / NIfTI-2 reading and writing through nifticlib (nifti2_io), .nii and .nii.gz.
// World frame: sform when sform_code > 0, else qform when qform_code > 0, else the voxel sizes.
#include <cstdint>
#include <filesystem>

#include "prostasim/segmentation/volume.hpp"

namespace prostasim {

struct NiftiReadLimits {
  // Refuse volumes larger than this many voxels (a memory cap; 512^3 by default).
  std::int64_t max_voxels = std::int64_t{512} * 512 * 512;
};

enum class NiftiVersion { nifti1, nifti2 };

// Label maps: any integer datatype, either byte order; a float file is accepted only when every
// value is an exact integer. Throws InputError naming the file and the problem.
LabelImage read_label_image(const std::filesystem::path& path, const NiftiReadLimits& limits = {});
IntensityImage read_intensity_image(const std::filesystem::path& path,
                                    const NiftiReadLimits& limits = {});

// Atomic writes (temp + rename). .nii.gz compresses. Labels are written as int16 when they fit.
void write_label_image(const std::filesystem::path& path, const LabelImage& image,
                       NiftiVersion version = NiftiVersion::nifti1);
void write_intensity_image(const std::filesystem::path& path, const IntensityImage& image,
                           NiftiVersion version = NiftiVersion::nifti1);

}  // namespace prostasim
