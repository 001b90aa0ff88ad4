#pragma once
// What every solve returns instead of printing (Ceres-style summary).
#include <limits>
#include <string>

namespace prostasim::fem {

enum class SolveStatus {
  success,
  not_positive_definite,  // Cholesky met a non-positive pivot (unconstrained body, bad penalty)
  inverted_element,       // a tetrahedron turned inside out (corotational deformation gradient)
  not_converged,          // iteration limit reached before the tolerance
  invalid_input,          // sizes do not match, matrix not factorised, empty system
  numerical_failure,      // NaN/Inf or a backend error
};

const char* to_string(SolveStatus status);

struct SolveSummary {
  SolveStatus status = SolveStatus::success;
  std::string message;
  // Relative residual ||A x - b|| / ||b|| of the last linear solve or Newton iteration; NaN when
  // not computed.
  double residual = std::numeric_limits<double>::quiet_NaN();
  int iterations = 0;  // Newton iterations (1 for a direct linear solve)
  double seconds = 0.0;

  bool ok() const { return status == SolveStatus::success; }
};

}  // namespace prostasim::fem
