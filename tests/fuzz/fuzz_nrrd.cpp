// The NRRD readers (teem) on arbitrary bytes: the header alone, as a plain label map and as a
// 3D Slicer segmentation (.seg.nrrd). A detached header may name data files beside it or
// anywhere: only regular files are read (devices, FIFOs and patterns are refused).
#include "fuzz_support.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/nrrd_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace prostasim;
  // A small cap keeps each execution fast; the size checks run before it matters.
  segmentation::NrrdReadLimits limits;
  limits.max_voxels = std::int64_t{1} << 24;
  // The data file a detached seed header names (make_corpus.py: detached.nhdr).
  static const bool data_file = [] {
    const std::uint8_t voxels[8] = {0, 1, 1, 2, 0, 2, 1, 0};
    (void)fuzz::write_input("voxels.raw", voxels, sizeof(voxels));
    return true;
  }();
  (void)data_file;
  const auto path = fuzz::write_input("input.seg.nrrd", data, size);
  fuzz::refusal_allowed([&] { (void)segmentation::read_nrrd_header(path, limits); });
  fuzz::refusal_allowed([&] { (void)segmentation::read_nrrd_label_image(path, limits); });
  fuzz::refusal_allowed([&] { (void)segmentation::read_slicer_segmentation(path, limits); });
  return 0;
}
