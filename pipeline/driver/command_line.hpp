#pragma once
// A stage's command line, expanded from its `args` templates.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipeline_spec.hpp"

namespace prostasim::driver {

// argv for the stage: the executable path first, then the expanded templates. Tokens:
//   {case} {data} {stage}            the case folder (".": stages run in it), data/, the stage
//   {in.NAME} {out.NAME} {param.NAME} one declared input / output path or parameter value
//   {inputs} {outputs} {params}       (a whole element) every one of them as --name value
//   {{ and }}                          literal braces
// Throws PipelineError naming the stage for an unknown token or a name the stage lacks (outside
// an optional group, which is then dropped instead).
std::vector<std::string> expand_command(const StageSpec& stage);

// The text a parameter value takes on a command line (strings bare, numbers as JSON writes them).
std::string parameter_text(const nlohmann::json& value);

// --facet-size-mm (kebab) or --facet_size_mm (snake).
std::string option_name(const std::string& key, const std::string& style);

// A command line for a shell: each argument quoted only when it needs it.
std::string shell_quote(const std::string& argument);
std::string shell_join(const std::vector<std::string>& argv);

}  // namespace prostasim::driver
