// The phantom description (phantom.json) as segmentation reads it: the phantom's parameters and
// the intensity atlas prostasim-segment takes from it.
#include "fuzz_support.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/intensity_segmentation.hpp"
#include "prostasim/segmentation/phantom.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace prostasim;
  nlohmann::json json;
  try {
    json = pipeline::read_json_file(fuzz::write_input("phantom.json", data, size));
  } catch (const pipeline::InputError&) {
    return 0;
  }
  // The phantom's parameters file stands for its command-line options: refusals are UsageError.
  try {
    (void)segmentation::PhantomParameters::from_json(json, "phantom.json");
  } catch (const pipeline::UsageError&) {
  }
  try {
    (void)segmentation::IntensityAtlas::from_phantom_json(json, "phantom.json");
  } catch (const pipeline::InputError&) {
  }
  return 0;
}
