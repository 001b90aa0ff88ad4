// A case's pipeline.toml on arbitrary text, read as `prostasim run` reads it (load_pipeline:
// parsed, merged over data/pipeline/default.toml unless use_defaults = false, built, executables
// resolved, graph checked), then ordered and every stage's command line expanded. Refusals are
// PipelineError (exit code 3) or InputError.
#include "command_line.hpp"
#include "fuzz_support.hpp"
#include "pipeline_spec.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "stage_graph.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace prostasim;
  using namespace prostasim::driver;
  fuzz::write_input("pipeline.toml", data, size);
  try {
    const PipelineSpec spec = load_pipeline(fuzz::scratch_dir(), fuzz::scratch_dir());
    (void)plan_order(spec, {});
    for (const auto& stage : spec.stages) (void)expand_command(stage);
  } catch (const PipelineError&) {
  } catch (const pipeline::InputError&) {
  }
  return 0;
}
