// The stage contract: atomic outputs, exit codes, hashes against known vectors.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/hashing.hpp"
#include "prostasim/pipeline/stage.hpp"

namespace fs = std::filesystem;
using namespace prostasim;

namespace {
fs::path scratch_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("prostasim_contract_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}
int files_in(const fs::path& dir) {
  int count = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(dir)) ++count;
  return count;
}
}  // namespace

TEST(AtomicFile, UncommittedWriteLeavesNothing) {
  const fs::path dir = scratch_dir("uncommitted");
  {
    pipeline::AtomicFile file(dir / "out.txt");
    std::ofstream(file.temp_path()) << "half";
  }
  EXPECT_FALSE(fs::exists(dir / "out.txt"));
  EXPECT_EQ(files_in(dir), 0);
}

TEST(AtomicFile, FailureKeepsThePreviousOutput) {
  const fs::path dir = scratch_dir("previous");
  pipeline::write_text_atomic(dir / "out.txt", "first\n");
  try {
    pipeline::AtomicFile file(dir / "out.txt");
    std::ofstream(file.temp_path()) << "second, interrupted";
    throw pipeline::InternalError("stage failed mid-write");
  } catch (const pipeline::InternalError&) {
  }
  EXPECT_EQ(pipeline::read_text_file(dir / "out.txt"), "first\n");
  EXPECT_EQ(files_in(dir), 1);
}

TEST(AtomicFile, CommitReplacesAndCreatesFolders) {
  const fs::path dir = scratch_dir("commit");
  pipeline::write_json_atomic(dir / "a" / "b.json", {{"volume_mm3", 1.5}});
  EXPECT_DOUBLE_EQ(pipeline::read_json_file(dir / "a" / "b.json").at("volume_mm3").get<double>(), 1.5);
}

TEST(ReadFiles, MissingAndMalformedAreInputErrorsNamingTheFile) {
  const fs::path dir = scratch_dir("read");
  try {
    pipeline::read_text_file(dir / "missing.txt");
    FAIL() << "no error";
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("missing.txt"), std::string::npos);
  }
  pipeline::write_text_atomic(dir / "bad.json", "{ not json");
  EXPECT_THROW(pipeline::read_json_file(dir / "bad.json"), pipeline::InputError);
  // nlohmann reports a number beyond double as out_of_range, not as a parse error.
  pipeline::write_text_atomic(dir / "overflow.json", "{\"young_modulus_kpa\": 1e999}");
  EXPECT_THROW(pipeline::read_json_file(dir / "overflow.json"), pipeline::InputError);
}

TEST(Hashing, MatchesKnownSha256Vectors) {
  // FIPS 180-2 test vectors.
  EXPECT_EQ(pipeline::sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(pipeline::sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  const fs::path dir = scratch_dir("hash");
  pipeline::write_text_atomic(dir / "abc.txt", "abc");
  EXPECT_EQ(pipeline::sha256_file_hex(dir / "abc.txt"), pipeline::sha256_hex("abc"));
}

TEST(RunStage, MapsErrorKindsToDistinctExitCodes) {
  EXPECT_EQ(pipeline::run_stage("t", [] {}), 0);
  EXPECT_EQ(pipeline::run_stage("t", [] { throw pipeline::UsageError("x"); }), 2);
  EXPECT_EQ(pipeline::run_stage("t", [] { throw pipeline::InputError("x"); }), 3);
  EXPECT_EQ(pipeline::run_stage("t", [] { throw pipeline::InternalError("x"); }), 1);
  EXPECT_EQ(pipeline::run_stage("t", [] { throw std::runtime_error("x"); }), 1);
}
