#pragma once
// The folders a test reads from: the source tree, ../shared and the built executables.
// They are compiled into one small file (test_paths.cpp) rather than passed to every test source
// as definitions, so a test file's object does not depend on where the clone lives (ccache hits
// across worktrees and fresh clones).
#include <filesystem>

namespace prostasim::testing {

std::filesystem::path source_dir();  // the project's source tree
std::filesystem::path shared_dir();  // ../shared (real label maps, reference data)
std::filesystem::path bin_dir();     // the built stage executables and the driver

}  // namespace prostasim::testing
