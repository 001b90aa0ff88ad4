#pragma once
// Viscoelastic relaxation of the guide force with one Prony term, by the hereditary integral
//   F(t) = integral_0^t R(t - t') dF_el(t'),   R(t) = 1 - g (1 - exp(-t / tau)),
// where F_el is the elastic (instantaneous) force history. Assumption (correspondence principle):
// every tissue relaxes with the same normalised function R under displacement-controlled contact,
// so displacements equal the elastic ones and only the force relaxes. Penalty springs (boundary
// effects) do not relax, so with springs active this is an approximation.
#include <vector>

namespace prostasim::diagnosis {

// F at each sample time, with F_el piecewise linear between samples (integrated exactly, so
// the result does not depend on the sampling beyond that interpolation). Times increasing.
std::vector<double> relax_force(const std::vector<double>& time_s, const std::vector<double>& elastic_force,
                                double relaxation_time_s, double relaxed_fraction);

}  // namespace prostasim::diagnosis
