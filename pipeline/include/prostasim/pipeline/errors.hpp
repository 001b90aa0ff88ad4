#pragma once
// Error kinds every stage distinguishes, and the exit codes they map to.
// Like deal.II: PROSTASIM_ASSERT is a debug-only check of the programmer's assumptions;
// PROSTASIM_CHECK is always on and throws for run-time conditions (bad input, failed solves).
#include <cassert>
#include <stdexcept>
#include <string>

namespace prostasim::pipeline {

// Distinct exit codes: scripts and the driver tell bad usage from bad input from a crash.
enum class ExitCode : int {
  success = 0,
  internal_failure = 1,
  usage = 2,
  bad_input = 3,
  interrupted = 130,
};

// The user called the stage wrongly (option missing, value out of range).
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// An input file or its content is unusable; the message names the file and the problem.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Something that should not happen did (a failed factorisation, a broken invariant).
class InternalError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace prostasim::pipeline

#define PROSTASIM_CHECK(condition, ErrorType, message) \
  do {                                                 \
    if (!(condition)) throw ErrorType(message);        \
  } while (false)

#ifdef NDEBUG
#define PROSTASIM_ASSERT(condition) ((void)0)
#else
#define PROSTASIM_ASSERT(condition) assert(condition)
#endif
