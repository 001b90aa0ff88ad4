#pragma once
// One driver per case: an exclusive flock on CASE/.prostasim.run.lock, held for the driver's
// life and released by the kernel when it dies, so a killed driver never leaves the case locked.
#include <filesystem>
#include <string>

namespace prostasim::driver {

class CaseBusyError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class RunMutex {
 public:
  // Throws CaseBusyError naming the other driver's pid when the case is locked (after waiting
  // up to wait_s seconds for it: `prostasim record` calls from parallel Snakemake jobs queue).
  RunMutex(const std::filesystem::path& case_dir, const std::string& what, double wait_s = 0.0);
  ~RunMutex();
  RunMutex(const RunMutex&) = delete;
  RunMutex& operator=(const RunMutex&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace prostasim::driver
