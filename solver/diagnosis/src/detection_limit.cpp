#include "prostasim/diagnosis/detection_limit.hpp"

#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::diagnosis {

double noncentrality_for_power(int dof, double alpha, double power) {
  PROSTASIM_CHECK(dof >= 1 && alpha > 0.0 && alpha < power && power < 1.0, pipeline::UsageError,
                  fmt::format("detection limit: need dof >= 1 and 0 < alpha ({}) < power ({}) < 1", alpha, power));
  // The power rises monotonically with the noncentrality: bracket, then bisect (to 1e-10 relative;
  // the figures are printed to three digits).
  double low = 0.0, high = 1.0;
  while (detection_probability(high, dof, alpha) < power) low = high, high *= 2.0;
  while (high - low > 1e-10 * high) {
    const double middle = 0.5 * (low + high);
    (detection_probability(middle, dof, alpha) < power ? low : high) = middle;
  }
  return 0.5 * (low + high);
}

std::vector<DetectionLimit> detection_limits(const Eigen::VectorXd& noncentrality_per_unit, const EffectSpec& candidate,
                                             const DetectionTest& test, const std::vector<double>& powers) {
  PROSTASIM_CHECK(noncentrality_per_unit.size() == static_cast<Eigen::Index>(candidate.parameters.size()),
                  pipeline::InternalError,
                  fmt::format("detection limit of {}: {} signatures for {} parameters", candidate.name,
                              noncentrality_per_unit.size(), candidate.parameters.size()));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<DetectionLimit> out;
  for (std::size_t k = 0; k < candidate.parameters.size(); ++k) {
    const EffectParameter& p = candidate.parameters[k];
    const double per_unit = noncentrality_per_unit[static_cast<Eigen::Index>(k)];
    for (const double power : powers) {
      DetectionLimit d;
      d.parameter = p.name;
      d.power = power;
      d.noncentrality_needed = noncentrality_for_power(test.dof, test.alpha, power);
      d.shift = per_unit > 0.0 ? std::sqrt(d.noncentrality_needed / per_unit) : std::numeric_limits<double>::infinity();
      d.lower_value = p.null_value - d.shift >= p.lower ? p.null_value - d.shift : nan;
      d.upper_value = p.null_value + d.shift <= p.upper ? p.null_value + d.shift : nan;
      out.push_back(d);
    }
  }
  return out;
}

}  // namespace prostasim::diagnosis
