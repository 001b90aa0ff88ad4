#include "test_paths.hpp"

namespace prostasim::testing {

std::filesystem::path source_dir() { return PROSTASIM_SOURCE_DIR; }
std::filesystem::path shared_dir() { return PROSTASIM_SHARED_DIR; }
std::filesystem::path bin_dir() { return PROSTASIM_BIN_DIR; }

}  // namespace prostasim::testing
