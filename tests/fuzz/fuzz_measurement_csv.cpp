// The CSV readers of markers, needle tip and force on arbitrary text: the marker definitions
// (markers.csv of the phantom or a user), the simulated and measured marker tracks and tip
// trajectories prostasim-compare reads, the measured indentation and insertion files
// prostasim-diagnose reads (markers, force, tip, needle force), and a guide trajectory file.
// Where a reader needs two files the other is a fixed valid one.
#include <fstream>

#include "fuzz_support.hpp"
#include "prostasim/contact/guide.hpp"
#include "prostasim/contact/marker_embedding.hpp"
#include "prostasim/diagnosis/comparison.hpp"
#include "prostasim/diagnosis/indentation_measurements.hpp"
#include "prostasim/diagnosis/insertion_measurements.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace {
std::filesystem::path fixed_file(const std::string& name, const std::string& text) {
  const auto path = prostasim::fuzz::scratch_dir() / name;
  std::ofstream(path, std::ios::trunc) << text;
  return path;
}

template <typename Read>
void refused_only_as_input_error(Read&& read) {
  try {
    read();
  } catch (const prostasim::pipeline::InputError&) {
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace prostasim;
  static const auto markers = fixed_file(
      "valid_markers.csv",
      "time_s,marker,x_mm,y_mm,z_mm,dx_mm,dy_mm,dz_mm\n0,1,1,2,3,0,0,0\n1,1,1,2.5,3,0,0.5,0\n");
  static const auto tip = fixed_file("valid_tip.csv", "time_s,depth_mm,x_mm,y_mm,z_mm\n0,0,0,0,0\n1,1,0,1,0\n");
  const auto path = fuzz::write_input("input.csv", data, size);
  refused_only_as_input_error([&] { (void)contact::read_marker_definitions(path); });
  refused_only_as_input_error([&] { (void)diagnosis::MarkerTracks::read_csv(path); });
  refused_only_as_input_error([&] { (void)diagnosis::TipTrajectory::read_csv(path); });
  refused_only_as_input_error([&] { (void)contact::GuideTrajectory::read_csv(path); });
  refused_only_as_input_error([&] { (void)diagnosis::IndentationMeasurements::read(path, std::nullopt); });
  refused_only_as_input_error([&] { (void)diagnosis::IndentationMeasurements::read(markers, path); });
  refused_only_as_input_error([&] { (void)diagnosis::InsertionMeasurements::read(path, std::nullopt); });
  refused_only_as_input_error([&] { (void)diagnosis::InsertionMeasurements::read(tip, path); });
  refused_only_as_input_error([&] { (void)diagnosis::InsertionMeasurements::read(tip, std::nullopt, path); });
  return 0;
}
