#pragma once
// What a reader says when it refuses a file: the InputError's message, or a marker that makes the
// test's expectation fail visibly when the call threw something else or nothing at all.
#include <exception>
#include <string>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::testing {

template <typename Callable>
std::string input_error_message(Callable&& call) {
  try {
    call();
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("WRONG EXCEPTION TYPE: ") + e.what();
  }
  return "NO EXCEPTION";
}

}  // namespace prostasim::testing
