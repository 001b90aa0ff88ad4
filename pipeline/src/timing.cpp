#include "prostasim/pipeline/timing.hpp"

#include <sys/resource.h>

namespace prostasim {

double peak_memory_mib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

}  // namespace prostasim
