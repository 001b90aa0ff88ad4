#pragma once
// Further constraint rounds of nonlinear tissue (scenario_runner.hpp, TissueBackend::
// begin_constraint_round): how many, when they stop and how each round's forces are chosen.
#include <string>

namespace prostasim::scenario {

// How the forces a further round equilibrates with follow from the rounds before.
// `none`: the previous round's Gauss-Seidel forces (a fixed-point iteration f <- G(f), which
// contracts only at the rate the reference tangent misses the current one: 0.3-0.5 in the first
// rounds of a push, 0.6-0.8 later). `aitken`: Aitken's Delta^2 relaxation of that iteration
// (Irons & Tuck; as partitioned fluid-structure coupling relaxes its interface forces, Kuettler &
// Wall 2008): f <- f + omega (G(f) - f) with omega from the last two residuals, so the slowest
// direction of the iteration is extrapolated instead of crawled along. The first further round
// is the same for both (omega = 1).
enum class RoundAcceleration { none, aitken };

// At most max_rounds rounds in all, ending early when a round moves the contact nodes (through
// the reference response to its force change) by at most tolerance_mm, i.e. when the previous
// round's equilibrium violated the rows by about that much (0.004 mm: 5 % of the markers' noise,
// 0.08 mm). Each further round also linearises the guide's distance about the previous round's
// equilibrium (TissueBackend::linearisation_displacement), so converged rounds give the exact
// contact at the step's end, not on the tangent plane at its start. Five rounds: on the coarse
// phantom (10 mm, 0.5 s steps against converged 0.1 s ones) the force error is 1.2 mN RMS at 5,
// 2.8 at 4, 17 at 3 (docs/benchmarks/diagnosis.md, "Neo-Hookean push and hold").
struct ConstraintRoundOptions {
  int max_rounds = 5;
  double tolerance_mm = 0.004;
  RoundAcceleration acceleration = RoundAcceleration::aitken;
  // Aitken's factor is kept within [omega_min, omega_max]: an overshooting or reversing
  // extrapolation (the active set changed between rounds) is damped, not followed.
  double omega_min = 0.1, omega_max = 4.0;
};

std::string to_string(RoundAcceleration acceleration);
// "none" | "aitken"; false for anything else.
bool round_acceleration_from_string(const std::string& text, RoundAcceleration& acceleration);

}  // namespace prostasim::scenario
