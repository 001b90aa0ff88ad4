// read_label_image on arbitrary bytes, as .nii and as .nii.gz (a seed that is already gzip is
// also read as it stands).
#include "fuzz_support.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/nifti_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace prostasim;
  // A small cap keeps each execution fast; the size checks run before it matters.
  segmentation::NiftiReadLimits limits;
  limits.max_voxels = std::int64_t{1} << 24;
  auto read = [&](const std::filesystem::path& path) {
    try {
      (void)segmentation::read_label_image(path, limits);
    } catch (const pipeline::InputError&) {
    }
  };
  fuzz::read_as_nifti_forms("labels", data, size, read);
  return 0;
}
