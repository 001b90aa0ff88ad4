#pragma once
// Linear interpolation in a sampled history: the interval of increasing sample times that holds t.
#include <algorithm>
#include <utility>
#include <vector>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::diagnosis {

// Index k and weight w with t in [t_k, t_{k+1}]: value = (1 - w) v_k + w v_{k+1}; held beyond
// the ends (w = 0 at the first sample, w = 1 at the last). InternalError without samples.
inline std::pair<std::size_t, double> time_bracket(const std::vector<double>& times, double t) {
  PROSTASIM_CHECK(!times.empty(), pipeline::InternalError, "prediction without samples");
  if (times.size() == 1 || t <= times.front()) return {0, 0.0};
  if (t >= times.back()) return {times.size() - 2, 1.0};
  const auto upper = std::upper_bound(times.begin(), times.end(), t);
  const std::size_t k = static_cast<std::size_t>(upper - times.begin()) - 1;
  return {k, (t - times[k]) / (times[k + 1] - times[k])};
}

}  // namespace prostasim::diagnosis
