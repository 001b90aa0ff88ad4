// read_intensity_image and read_nifti_header on arbitrary bytes, as .nii and as .nii.gz.
#include "fuzz_support.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/nifti_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace prostasim;
  segmentation::NiftiReadLimits limits;
  limits.max_voxels = std::int64_t{1} << 24;
  auto read = [&](const std::filesystem::path& path) {
    fuzz::refusal_allowed([&] { (void)segmentation::read_nifti_header(path, limits); });
    fuzz::refusal_allowed([&] { (void)segmentation::read_intensity_image(path, limits); });
  };
  fuzz::read_as_nifti_forms("image", data, size, read);
  return 0;
}
