#pragma once
// The stage graph implied by the files: a stage depends on every stage that writes a file it reads.
#include <map>
#include <set>
#include <string>
#include <vector>

#include "pipeline_spec.hpp"

namespace prostasim::driver {

// Throws PipelineError, naming the stage and file, for: two stages writing one path, an input
// that is neither an existing file nor some stage's output, and a cycle (with its path).
void check_graph(const PipelineSpec& spec);

// stage -> the stages it reads from (direct upstream).
std::map<std::string, std::set<std::string>> direct_upstream(const PipelineSpec& spec);

// The stage (if any) whose declared output is `path` or a folder holding it.
std::string producer_of(const PipelineSpec& spec, const std::string& declared_path);

// Every stage in dependency order (ties by name), restricted to `wanted` and their upstream
// when `wanted` is not empty. Throws PipelineError for an unknown stage name.
std::vector<std::string> plan_order(const PipelineSpec& spec,
                                    const std::vector<std::string>& wanted);

// The stages downstream of `name` (transitively), excluding itself.
std::set<std::string> downstream_of(const PipelineSpec& spec, const std::string& name);

}  // namespace prostasim::driver
