#pragma once
// Every stage parses its command line the same way: --help prints and exits 0, any other
// parse error is a UsageError (exit code 2 through run_stage).
#include <cstdlib>

#include <CLI/CLI.hpp>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::stages {

inline void parse_stage_options(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    std::exit(app.exit(e));
  } catch (const CLI::ParseError& e) {
    throw pipeline::UsageError(e.what());
  }
}

}  // namespace prostasim::stages
