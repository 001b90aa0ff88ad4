#include "prostasim/fem/solve_summary.hpp"

namespace prostasim::fem {

const char* to_string(SolveStatus status) {
  switch (status) {
    case SolveStatus::success: return "success";
    case SolveStatus::not_positive_definite: return "not_positive_definite";
    case SolveStatus::inverted_element: return "inverted_element";
    case SolveStatus::not_converged: return "not_converged";
    case SolveStatus::invalid_input: return "invalid_input";
    case SolveStatus::numerical_failure: return "numerical_failure";
  }
  return "unknown";
}

}  // namespace prostasim::fem
