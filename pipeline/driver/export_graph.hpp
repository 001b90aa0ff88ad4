#pragma once
// The case's stage graph for an existing workflow engine (GNU make, Snakemake), so the same
// stages run on a cluster under it. The engines decide staleness their own way (make: mtimes).
#include <string>

#include "pipeline_spec.hpp"

namespace prostasim::driver {

std::string export_makefile(const PipelineSpec& spec);
std::string export_snakefile(const PipelineSpec& spec);

}  // namespace prostasim::driver
