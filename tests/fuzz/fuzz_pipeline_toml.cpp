// A case's pipeline.toml on arbitrary text: parsed, merged over the defaults, built into the
// stage graph, checked, ordered, and every stage's command line expanded, as `prostasim run`
// does before it starts anything. Refusals are PipelineError (exit code 3) or InputError.
#include <string>
#include <vector>

#include "command_line.hpp"
#include "fuzz_support.hpp"
#include "pipeline_spec.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "stage_graph.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace prostasim;
  using namespace prostasim::driver;
  static const nlohmann::json defaults = toml_to_json(
      read_text_file(std::filesystem::path(data_dir()) / "pipeline" / "default.toml"),
      "default.toml");
  try {
    const nlohmann::json case_json = toml_to_json(fuzz::as_text(data, size), "pipeline.toml");
    nlohmann::json merged = defaults;
    merge_json(merged, case_json);
    const PipelineSpec spec = build_pipeline(merged, fuzz::scratch_dir(), fuzz::scratch_dir());
    check_graph(spec);
    (void)plan_order(spec, {});
    for (const auto& stage : spec.stages) (void)expand_command(stage);
  } catch (const PipelineError&) {
  } catch (const InputError&) {
  }
  return 0;
}
