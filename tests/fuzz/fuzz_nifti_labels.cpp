// read_label_image on arbitrary bytes, as .nii and as .nii.gz (a seed that is already gzip is
// also read as it stands).
#include "fuzz_support.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/nifti_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace prostasim;
  // A small cap keeps each execution fast; the size checks run before it matters.
  NiftiReadLimits limits;
  limits.max_voxels = std::int64_t{1} << 24;
  auto read = [&](const std::filesystem::path& path) {
    try {
      (void)read_label_image(path, limits);
    } catch (const InputError&) {
    }
  };
  if (fuzz::starts_like_gzip(data, size)) {
    read(fuzz::write_input("as_given.nii.gz", data, size));
    return 0;
  }
  read(fuzz::write_input("labels.nii", data, size));
  read(fuzz::write_gzipped("labels.nii.gz", data, size));
  return 0;
}
