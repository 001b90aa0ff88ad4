#pragma once
// `prostasim init`: a case folder with a pipeline.toml holding only what differs from the defaults.
#include <filesystem>
#include <string>

namespace prostasim::driver {

struct InitOptions {
  std::filesystem::path case_dir;
  std::string labels;       // a user's label map (NIfTI), copied into CASE/input/
  std::string label_table;  // its label,organ table, copied into CASE/input/
  std::string markers;      // optional marker CSV (enables twin/compare/diagnose on user data)
  std::string targets;      // optional needle targets (CSV or .mrk.json): enables the plan stage
  bool phantom = false;
  long long seed = -1;      // phantom seed override; -1 keeps the default
  bool force = false;       // overwrite an existing pipeline.toml
};

// Throws PipelineError (bad input) or std::runtime_error; prints what it made.
void init_case(const InitOptions& options);

}  // namespace prostasim::driver
