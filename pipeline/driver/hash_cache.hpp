#pragma once
// Content hashes of case files, cached by (size, mtime, inode) so an unchanged file is not read
// again. The cache only saves time: a touched file is re-hashed, and equal content means equal
// hash, so `touch` alone never makes a stage stale.
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

namespace prostasim::driver {

class HashCache {
 public:
  explicit HashCache(std::filesystem::path cache_file);  // loads it when present and valid

  // SHA-256 of a file (of a JSON file: of its content without run-time figures, see
  // run_time_figures.hpp); of a folder: of its sorted relative paths and their files' hashes
  // (hidden names such as half-written temporaries skipped). Empty when the path is missing.
  std::string hash(const std::filesystem::path& path);
  void save();  // atomic; silently keeps the old cache when the case is read-only

 private:
  std::string hash_file(const std::filesystem::path& path);
  std::filesystem::path cache_file_;
  nlohmann::json entries_ = nlohmann::json::object();
  bool dirty_ = false;
};

}  // namespace prostasim::driver
