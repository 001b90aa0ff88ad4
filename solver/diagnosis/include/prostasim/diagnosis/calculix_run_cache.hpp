#pragma once
// Reuse of finished CalculiX runs (prostasim-twin --truth-ccx-cache): the twin's trials that
// differ only in what is applied after ccx (the noise seed, viscoelastic_relaxation on the force)
// give ccx byte-identical decks, and a contact-loaded run costs minutes. A run is kept and found
// again by a key of everything that determines ccx's output: the deck's bytes (SHA-256), the ccx
// executable's bytes (SHA-256; its version is not enough: builds with other equation solvers
// print the same one) and its version, and the thread count (1: the same bytes every run). A
// reused run gives the files ccx would have written (truth.dat, truth.sta, the log), so the
// twin's outputs are the same bytes whether ccx ran or not.
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

namespace prostasim::diagnosis {

struct CalculixRunKey {
  nlohmann::json key;       // deck_sha256, ccx_sha256, ccx_version, threads
  std::string name;         // the entry's file stem in the cache folder (from the key's hash)
  std::string deck_sha256;
};

// The first `ccx` on the PATH (InputError naming --truth calculix when there is none).
std::filesystem::path calculix_executable();

CalculixRunKey calculix_run_key(const std::filesystem::path& deck, const std::string& ccx_version, int threads);

// When `cache_dir` holds a finished run of `key`: writes its files beside `deck` (the deck's stem
// with .dat, .sta and .ccx.log, as ccx names them) and returns true.
bool reuse_calculix_run(const std::filesystem::path& cache_dir, const CalculixRunKey& key,
                        const std::filesystem::path& deck);

// Keeps the finished run beside `deck` in `cache_dir` (atomically: the entry's record is written
// last, so an interrupted store is never found).
void keep_calculix_run(const std::filesystem::path& cache_dir, const CalculixRunKey& key,
                       const std::filesystem::path& deck);

}  // namespace prostasim::diagnosis
