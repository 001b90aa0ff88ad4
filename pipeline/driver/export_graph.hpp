#pragma once
// The case's stage graph for an existing workflow engine (GNU make, Snakemake), so the same
// stages run on a cluster under it. The engines decide staleness their own way (make: mtimes).
#include <string>

#include "pipeline_spec.hpp"

namespace prostasim::driver {

std::string export_makefile(const PipelineSpec& spec);
// CASE/.prostasim/commands/STAGE.cmd, prerequisites of the exported Makefile's rules: rewritten
// only when a stage's command line changed, so make sees parameter changes as a newer file.
void write_command_stamps(const PipelineSpec& spec);
std::string export_snakefile(const PipelineSpec& spec);

}  // namespace prostasim::driver
