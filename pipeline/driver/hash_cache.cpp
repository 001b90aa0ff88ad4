#include "hash_cache.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <vector>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/hashing.hpp"
#include "run_time_figures.hpp"

namespace prostasim::driver {
namespace fs = std::filesystem;
using nlohmann::json;

// 2: JSON files hash without their run-time figures (run_time_figures.hpp); digests cached by
// version 1 were of the bytes.
constexpr int kCacheVersion = 2;

namespace {
// An entry hash_file can compare without a type error; others are dropped (they only cost time).
bool well_formed(const json& entry) {
  if (!entry.is_object() || !entry.contains("sha256") || !entry["sha256"].is_string()) return false;
  for (const char* key : {"size", "mtime_ns", "inode"})
    if (!entry.contains(key) || !entry[key].is_number_integer()) return false;
  return true;
}
}  // namespace

HashCache::HashCache(fs::path cache_file) : cache_file_(std::move(cache_file)) {
  if (!fs::is_regular_file(cache_file_)) return;
  try {
    json loaded = pipeline::read_json_file(cache_file_);
    // json == int is false for any other type, so a damaged file cannot throw here.
    if (loaded.is_object() && loaded.contains("version") && loaded["version"] == kCacheVersion &&
        loaded.contains("files") && loaded["files"].is_object())
      for (const auto& [path, entry] : loaded.at("files").items())
        if (well_formed(entry)) entries_[path] = entry;
  } catch (const std::exception&) {
    // A damaged cache is only lost time: start empty.
  }
}

std::string HashCache::hash_file(const fs::path& path) {
  struct stat info {};
  if (::stat(path.c_str(), &info) != 0) return "";
  const long long mtime_ns =
      static_cast<long long>(info.st_mtim.tv_sec) * 1000000000LL + info.st_mtim.tv_nsec;
  const std::string key = path.string();
  auto found = entries_.find(key);
  if (found != entries_.end() && found->value("size", -1LL) == info.st_size &&
      found->value("mtime_ns", -1LL) == mtime_ns &&
      found->value("inode", -1LL) == static_cast<long long>(info.st_ino))
    return found->value("sha256", "");
  std::string digest;
  if (path.extension() == ".json")
    digest = json_content_sha256(path).value_or(std::string());
  if (digest.empty()) digest = pipeline::sha256_file_hex(path);
  // Like git's "racily clean" rule: a file changed within the file system's timestamp
  // granularity of our look could change again without its mtime moving. Trust only old ones.
  const auto now_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                          std::chrono::system_clock::now().time_since_epoch())
                          .count();
  if (now_ns - mtime_ns < 2000000000LL) return digest;
  entries_[key] = {{"size", static_cast<long long>(info.st_size)},
                   {"mtime_ns", mtime_ns},
                   {"inode", static_cast<long long>(info.st_ino)},
                   {"sha256", digest}};
  dirty_ = true;
  return digest;
}

std::string HashCache::hash(const fs::path& path) {
  std::error_code ec;
  if (fs::is_regular_file(path, ec)) return hash_file(path);
  if (!fs::is_directory(path, ec)) return "";
  std::vector<std::pair<std::string, fs::path>> files;
  for (auto it = fs::recursive_directory_iterator(path, ec); !ec && it != fs::end(it);
       it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (!name.empty() && name[0] == '.') {
      if (it->is_directory()) it.disable_recursion_pending();
      continue;
    }
    if (it->is_regular_file()) files.emplace_back(fs::relative(it->path(), path).string(), it->path());
  }
  std::sort(files.begin(), files.end());
  std::string listing = "folder\n";
  for (const auto& [relative, absolute] : files)
    listing += relative + '\0' + hash_file(absolute) + '\n';
  return pipeline::sha256_hex(listing);
}

void HashCache::save() {
  if (!dirty_) return;
  try {
    pipeline::write_json_atomic(cache_file_, json{{"version", kCacheVersion}, {"files", entries_}});
    dirty_ = false;
  } catch (const std::exception&) {
  }
}

}  // namespace prostasim::driver
