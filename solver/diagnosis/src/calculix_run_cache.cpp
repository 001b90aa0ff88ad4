#include "prostasim/diagnosis/calculix_run_cache.hpp"

#include <unistd.h>

#include <cstdlib>
#include <sstream>

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/hashing.hpp"

namespace fs = std::filesystem;

namespace prostasim::diagnosis {

namespace {

// The files of a run beside its deck, as ccx and fem::run_calculix name them.
const char* const kept_suffixes[] = {".dat", ".sta", ".ccx.log"};

fs::path beside(const fs::path& deck, const std::string& suffix) {
  return deck.parent_path() / (deck.stem().string() + suffix);
}

fs::path entry(const fs::path& cache_dir, const CalculixRunKey& key, const std::string& suffix) {
  return cache_dir / (key.name + suffix);
}

}  // namespace

fs::path calculix_executable() {
  const char* path = std::getenv("PATH");
  std::istringstream dirs(path ? path : "");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    const fs::path candidate = fs::path(dir.empty() ? "." : dir) / "ccx";
    std::error_code ec;
    if (fs::is_regular_file(candidate, ec) && ::access(candidate.c_str(), X_OK) == 0) return candidate;
  }
  throw pipeline::InputError(
      "--truth calculix needs CalculiX's ccx on the PATH (Debian: apt install calculix-ccx); it was not found. "
      "Install it, or choose --truth same or fine-mesh");
}

CalculixRunKey calculix_run_key(const fs::path& deck, const std::string& ccx_version, int threads) {
  CalculixRunKey k;
  k.deck_sha256 = pipeline::sha256_file_hex(deck);
  k.key = {{"deck_sha256", k.deck_sha256},
           {"ccx_sha256", pipeline::sha256_file_hex(calculix_executable())},
           {"ccx_version", ccx_version},
           {"threads", threads}};
  k.name = "ccx_" + pipeline::sha256_hex(k.key.dump()).substr(0, 24);
  return k;
}

bool reuse_calculix_run(const fs::path& cache_dir, const CalculixRunKey& key, const fs::path& deck) {
  const fs::path record = entry(cache_dir, key, ".json");
  if (!fs::exists(record)) return false;
  // A record of another key under the same name (a truncated-hash collision) is not this run.
  if (pipeline::read_json_file(record).value("key", nlohmann::json()) != key.key) return false;
  for (const char* suffix : kept_suffixes)
    pipeline::write_text_atomic(beside(deck, suffix), pipeline::read_text_file(entry(cache_dir, key, suffix)));
  return true;
}

void keep_calculix_run(const fs::path& cache_dir, const CalculixRunKey& key, const fs::path& deck) {
  fs::create_directories(cache_dir);
  for (const char* suffix : kept_suffixes)
    pipeline::write_text_atomic(entry(cache_dir, key, suffix), pipeline::read_text_file(beside(deck, suffix)));
  pipeline::write_json_atomic(entry(cache_dir, key, ".json"), {{"key", key.key}});
}

}  // namespace prostasim::diagnosis
