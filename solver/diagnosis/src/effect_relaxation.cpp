#include "prostasim/diagnosis/effect_relaxation.hpp"

#include <cmath>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::diagnosis {

std::vector<double> relax_force(const std::vector<double>& time_s, const std::vector<double>& elastic_force,
                                double tau, double g) {
  PROSTASIM_CHECK(time_s.size() == elastic_force.size(), pipeline::InternalError, "relax_force: sizes differ");
  PROSTASIM_CHECK(tau > 0.0, pipeline::InputError, "relaxation time must be positive");
  std::vector<double> force(time_s.size(), 0.0);
  if (time_s.empty()) return force;
  // A jump at the first sample (force present at t0) counts as a step at t0.
  const double initial = elastic_force.front();
  // Each segment [t_a, t_b] with slope s contributes, at t >= t_b,
  //   s [ (1 - g)(t_b - t_a) + g tau (exp(-(t - t_b)/tau) - exp(-(t - t_a)/tau)) ].
  // The exponential part is carried as a sum that decays by exp(-dt/tau) per step.
  double elastic_part = initial * (1.0 - g);  // long-term share of the integrated increments
  double memory = initial * g;                // exponentially fading share
  force[0] = initial;
  for (std::size_t k = 1; k < time_s.size(); ++k) {
    const double dt = time_s[k] - time_s[k - 1];
    PROSTASIM_CHECK(dt > 0.0, pipeline::InputError, "relax_force: times must increase");
    const double slope = (elastic_force[k] - elastic_force[k - 1]) / dt;
    const double decay = std::exp(-dt / tau);
    elastic_part += (1.0 - g) * slope * dt;
    memory = memory * decay + g * slope * tau * (1.0 - decay);
    force[k] = elastic_part + memory;
  }
  return force;
}

}  // namespace prostasim::diagnosis
