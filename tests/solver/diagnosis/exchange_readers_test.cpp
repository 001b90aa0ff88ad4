// One reader per exchange file kind: prostasim-compare's MarkerTracks / TipTrajectory and the
// diagnosis's IndentationMeasurements / InsertionMeasurements see the same rows and refuse the
// same files (units, time, positions), each naming the file.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>

#include <gtest/gtest.h>

#include "prostasim/diagnosis/comparison.hpp"
#include "prostasim/diagnosis/indentation_measurements.hpp"
#include "prostasim/diagnosis/insertion_measurements.hpp"
#include "prostasim/pipeline/errors.hpp"

using namespace prostasim;
using namespace prostasim::diagnosis;
namespace fs = std::filesystem;

namespace {
fs::path file_with(const std::string& name, const std::string& text) {
  const fs::path path = fs::path(::testing::TempDir()) / name;
  std::ofstream(path, std::ios::trunc) << text;
  return path;
}
std::string refusal(const std::function<void()>& read) {
  try {
    read();
  } catch (const pipeline::InputError& e) {
    return e.what();
  }
  return "(accepted)";
}
}  // namespace

TEST(ExchangeReaders, BothMarkerReadersSeeTheSameRows) {
  const fs::path f = file_with("markers_same.csv",
                               "time_s,marker,x_mm,y_mm,z_mm,dx_mm,dy_mm,dz_mm\n"
                               "0,1,1,2,3,0,0,0\n0,2,4,5,6,0,0,0\n0.5,1,1,2.25,3,0,0.25,0\n0.5,2,4,5.5,6,0,0.5,0\n");
  const MarkerTracks tracks = MarkerTracks::read_csv(f);
  const IndentationMeasurements m = IndentationMeasurements::read(f, std::nullopt);
  ASSERT_EQ(m.markers.size(), 4u);
  for (const MarkerMeasurement& s : m.markers) {
    const auto& series = tracks.samples_by_marker.at(s.marker);
    const auto it = std::find_if(series.begin(), series.end(), [&](const auto& t) { return t.time_s == s.time_s; });
    ASSERT_NE(it, series.end());
    EXPECT_EQ(it->displacement_mm, s.displacement_mm);
  }
  EXPECT_EQ(tracks.reference_position_mm, m.reference_position_mm);
}

TEST(ExchangeReaders, TheSameFilesAreRefusedByBoth) {
  const fs::path ms = file_with("markers_ms.csv", "time_ms,marker,dx_mm,dy_mm,dz_mm\n0,1,0,0,0\n500,1,0,0.1,0\n");
  for (const std::string& what : {refusal([&] { MarkerTracks::read_csv(ms); }),
                                  refusal([&] { IndentationMeasurements::read(ms, std::nullopt); })}) {
    EXPECT_NE(what.find("\"time_ms\" where \"time_s\""), std::string::npos) << what;
    EXPECT_NE(what.find("markers_ms.csv"), std::string::npos) << what;
  }
  const fs::path moved = file_with("markers_moved.csv", "time_s,marker,x_mm,y_mm,z_mm,dx_mm,dy_mm,dz_mm\n"
                                                        "0,1,1,2,3,0,0,0\n1,1,1,9,3,0,0.1,0\n");
  for (const std::string& what : {refusal([&] { MarkerTracks::read_csv(moved); }),
                                  refusal([&] { IndentationMeasurements::read(moved, std::nullopt); })})
    EXPECT_NE(what.find("x - dx changes"), std::string::npos) << what;
  const fs::path tip_ms = file_with("tip_ms.csv", "time_ms,depth_mm,x_mm,y_mm,z_mm\n0,0,0,0,0\n1000,1,0,1,0\n");
  for (const std::string& what : {refusal([&] { TipTrajectory::read_csv(tip_ms); }),
                                  refusal([&] { InsertionMeasurements::read(tip_ms, std::nullopt); })})
    EXPECT_NE(what.find("\"time_ms\" where \"time_s\""), std::string::npos) << what;
  const fs::path back = file_with("tip_back.csv", "time_s,depth_mm,x_mm,y_mm,z_mm\n0,2,0,0,0\n1,1,0,1,0\n");
  for (const std::string& what : {refusal([&] { TipTrajectory::read_csv(back); }),
                                  refusal([&] { InsertionMeasurements::read(back, std::nullopt); })})
    EXPECT_NE(what.find("decreases"), std::string::npos) << what;
}
