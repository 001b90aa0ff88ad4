#pragma once
// Shared by the fuzz targets (libFuzzer's LLVMFuzzerTestOneInput): a private scratch folder per
// process, and the contract under test: a reader of user files may refuse an input only with
// InputError (exit code 3, naming the file). Any other exception escaping, a crash, a leak or
// undefined behaviour is a finding.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include <zlib.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::fuzz {

// One read of a fuzz input: refusing it with InputError is the reader's right; anything else
// escapes to libFuzzer as a finding.
template <typename Read>
void refusal_allowed(Read&& read) {
  try {
    read();
  } catch (const pipeline::InputError&) {
  }
}

inline const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    const auto path = std::filesystem::temp_directory_path() /
                      ("prostasim-fuzz-" + std::to_string(static_cast<long>(::getpid())));
    std::filesystem::create_directories(path);
    return path;
  }();
  return dir;
}

inline std::filesystem::path write_input(const std::string& name, const std::uint8_t* data,
                                         std::size_t size) {
  const auto path = scratch_dir() / name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

// The input gzip-compressed (so the .gz reading path sees valid streams of fuzzed content).
inline std::filesystem::path write_gzipped(const std::string& name, const std::uint8_t* data,
                                           std::size_t size) {
  const auto path = scratch_dir() / name;
  gzFile out = gzopen(path.c_str(), "wb1");
  if (out != nullptr) {
    if (size > 0) gzwrite(out, data, static_cast<unsigned>(size));
    gzclose(out);
  }
  return path;
}

inline bool starts_like_gzip(const std::uint8_t* data, std::size_t size) {
  return size >= 2 && data[0] == 0x1f && data[1] == 0x8b;
}

inline std::string as_text(const std::uint8_t* data, std::size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

// The NIfTI readers see a fuzz input in every form a user's file can take: a gzip stream as given
// (name .nii.gz), otherwise the bytes as a .nii and the same bytes gzip-compressed as a .nii.gz.
template <typename Read>
void read_as_nifti_forms(const std::string& stem, const std::uint8_t* data, std::size_t size,
                         Read&& read) {
  if (starts_like_gzip(data, size)) {
    read(write_input("as_given.nii.gz", data, size));
    return;
  }
  read(write_input(stem + ".nii", data, size));
  read(write_gzipped(stem + ".nii.gz", data, size));
}

}  // namespace prostasim::fuzz
