// Writes on a full disk (a 16 KiB tmpfs) are errors that name the file and the reason, leave no
// temporary behind and keep the previous output.
#include <gtest/gtest.h>

#include <string>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "error_message.hpp"
#include "tiny_tmpfs.hpp"

namespace prostasim::pipeline {
namespace {

// Not compressible, larger than the file system.
std::string bytes_larger_than_the_disk() {
  std::string text;
  unsigned state = 12345;
  for (int i = 0; i < 64 * 1024; ++i) {
    state = state * 1103515245u + 12345u;
    text += static_cast<char>('a' + (state >> 16) % 26);
  }
  return text;
}

using testing::internal_error_message;

TEST(FullDisk, TextWriteFailsNamingTheFileAndKeepsThePreviousOutput) {
  testing::TinyTmpfs disk("text");
  if (!disk.available()) GTEST_SKIP() << disk.why();
  const auto target = disk.path() / "report.json";
  pipeline::write_text_atomic(target, "{\"previous\": true}\n");
  const std::string message =
      internal_error_message([&] { pipeline::write_text_atomic(target, bytes_larger_than_the_disk()); });
  EXPECT_NE(message.find("report.json"), std::string::npos) << message;
  EXPECT_NE(message.find("No space left on device"), std::string::npos) << message;
  EXPECT_EQ(pipeline::read_text_file(target), "{\"previous\": true}\n");
  EXPECT_EQ(disk.listing(), "report.json ");
}

TEST(FullDisk, CsvAndJsonWritesFailWithoutLeavingTemporaries) {
  testing::TinyTmpfs disk("csv");
  if (!disk.available()) GTEST_SKIP() << disk.why();
  pipeline::CsvTable table({"time_s", "note"});
  for (int row = 0; row < 400; ++row) table.add_row({std::to_string(row), bytes_larger_than_the_disk().substr(row * 100, 100)});
  EXPECT_NE(internal_error_message([&] { table.write(disk.path() / "table.csv"); }), "NO EXCEPTION");
  nlohmann::json big = nlohmann::json::array();
  for (int i = 0; i < 4000; ++i) big.push_back(i * 1.2345678901);
  EXPECT_NE(internal_error_message([&] { pipeline::write_json_atomic(disk.path() / "big.json", big); }),
            "NO EXCEPTION");
  EXPECT_EQ(disk.listing(), "");
}

}  // namespace
}  // namespace prostasim::pipeline
