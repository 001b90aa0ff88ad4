#pragma once
// The pipeline file: what each stage runs, reads, writes and is parameterised by.
// data/pipeline/default.toml holds the defaults; CASE/pipeline.toml overrides them key by key.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace prostasim::driver {

// One element of a stage's `args`: a single template string, or (from a nested array) an
// optional group that is left out as a whole when it names an input, output or parameter the
// stage does not have.
struct ArgTemplate {
  std::vector<std::string> pieces;
  bool optional_group = false;
};

struct StageSpec {
  std::string name;
  std::string description;
  std::string executable;                     // as declared ("prostasim-mesh" or a path)
  std::filesystem::path executable_path;      // resolved, absolute
  std::string executable_problem;             // why it cannot run (not found...), else empty
  std::map<std::string, std::string> inputs;  // name -> path (relative to the case or absolute)
  std::map<std::string, std::string> outputs;
  nlohmann::json parameters = nlohmann::json::object();
  std::vector<ArgTemplate> args;
  std::string option_style = "kebab";  // how {params} spells names: kebab or snake
  bool enabled = true;
};

struct PipelineSpec {
  std::filesystem::path case_dir;  // absolute
  std::filesystem::path bin_dir;   // absolute
  std::vector<StageSpec> stages;   // enabled stages only, sorted by name
  std::vector<std::string> disabled_stages;
  std::vector<std::filesystem::path> sources;  // files merged, lowest priority first

  const StageSpec* find(const std::string& name) const;
  // Absolute, normalised location of a declared path.
  std::filesystem::path resolve(const std::string& declared) const;
};

// Thrown for anything wrong with the pipeline file or the case (exit code 3).
class PipelineError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Reads the defaults (unless the case says use_defaults = false) and CASE/pipeline.toml, merges
// them, resolves executables and checks the graph. bin_dir_override wins over the files.
PipelineSpec load_pipeline(const std::filesystem::path& case_dir,
                           const std::filesystem::path& default_bin_dir,
                           const std::string& bin_dir_override = "");

// Parses TOML text into JSON (tables -> objects, arrays -> arrays). Throws PipelineError.
nlohmann::json toml_to_json(const std::string& text, const std::string& source_name);

// Deep merge: objects merge key by key, everything else in `override_value` replaces.
void merge_json(nlohmann::json& base, const nlohmann::json& override_value);

// Builds the spec from merged JSON (no file access except resolving executables).
PipelineSpec build_pipeline(const nlohmann::json& merged, const std::filesystem::path& case_dir,
                            const std::filesystem::path& bin_dir);

}  // namespace prostasim::driver
