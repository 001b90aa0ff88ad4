#pragma once
// What a call says when it fails: the message of the error type the test expects, or a marker
// that makes the test's expectation fail visibly when the call threw something else or nothing.
#include <exception>
#include <string>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::testing {

template <typename ExpectedError, typename Callable>
std::string error_message(Callable&& call) {
  try {
    call();
  } catch (const ExpectedError& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("WRONG EXCEPTION TYPE: ") + e.what();
  }
  return "NO EXCEPTION";
}

// A reader's refusal of a file (InputError, exit code 3).
template <typename Callable>
std::string input_error_message(Callable&& call) {
  return error_message<pipeline::InputError>(call);
}

// A failed write or another broken step (InternalError, exit code 1).
template <typename Callable>
std::string internal_error_message(Callable&& call) {
  return error_message<pipeline::InternalError>(call);
}

}  // namespace prostasim::testing
