#pragma once
// Helpers for tests that ask an independent peer (nibabel, via Debian's /usr/bin/python3).

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "scratch_dir.hpp"
#include "test_paths.hpp"

namespace prostasim::testing {

inline const char* system_python() { return "/usr/bin/python3"; }

inline std::filesystem::path nibabel_peer_script() {
  return prostasim::testing::source_dir() / "tests/segmentation/nibabel_peer.py";
}

inline std::filesystem::path nibabel_data_dir() {
  return "/usr/lib/python3/dist-packages/nibabel/tests/data";
}

inline std::filesystem::path shared_real_dir() {
  return prostasim::testing::shared_dir() / "data/real";
}

// Runs a shell command; returns its stdout; throws when it exits non-zero.
inline std::string run_command(const std::string& command) {
  std::string output;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (!pipe) throw std::runtime_error("cannot run: " + command);
  std::array<char, 4096> buffer{};
  std::size_t n = 0;
  while ((n = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0) output.append(buffer.data(), n);
  const int status = ::pclose(pipe);
  if (status != 0) throw std::runtime_error("command failed (" + std::to_string(status) + "): " + command);
  return output;
}

inline std::string quoted(const std::filesystem::path& path) { return "'" + path.string() + "'"; }

inline std::string run_peer(const std::string& arguments) {
  return run_command(std::string(system_python()) + " " + quoted(nibabel_peer_script()) + " " +
                     arguments);
}

inline std::vector<double> read_raw_doubles(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  in.seekg(0, std::ios::end);
  const auto size = static_cast<std::size_t>(in.tellg());
  in.seekg(0);
  std::vector<double> values(size / sizeof(double));
  in.read(reinterpret_cast<char*>(values.data()), static_cast<std::streamsize>(size));
  return values;
}

}  // namespace prostasim::testing
