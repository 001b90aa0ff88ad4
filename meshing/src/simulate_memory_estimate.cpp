#include "prostasim/meshing/simulate_memory_estimate.hpp"

#include <cmath>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::meshing {

double simulate_peak_memory_estimate_mib(long long nodes) {
  // Least-squares fit to the peak RSS of prostasim-simulate --mode dynamic (indentation) on the
  // phantom meshed to 2,668, 7,924 and 13,185 nodes (167, 630 and 1,206 MiB; the fit is within
  // 1% of each); see docs/benchmarks/meshing.md. The condensed mode needs less (94, 254, 489 MiB).
  constexpr double base_mib = 29.0;
  constexpr double mib_per_kilonode_4_3 = 37.84;
  return base_mib + mib_per_kilonode_4_3 * std::pow(double(nodes) / 1000.0, 4.0 / 3.0);
}

std::string check_simulate_memory(long long nodes, long long tets, const SimulateMemoryBudget& budget,
                                  const std::string& source) {
  const double estimate = simulate_peak_memory_estimate_mib(nodes);
  const std::string what = fmt::format(
      "{}: the mesh has {} nodes ({} tetrahedra); prostasim-simulate would need about {:.0f} MiB "
      "at its peak (dynamic mode, estimated from the node count)",
      source, nodes, tets, estimate);
  PROSTASIM_CHECK(estimate <= budget.limit_mib, pipeline::InputError,
                  fmt::format("{}, above the hard budget of {:.0f} MiB: lower --target-tets "
                              "(pipeline.toml [stages.mesh.parameters] target_tets) or raise "
                              "--memory-limit-mib (pipeline.toml [stages.mesh.parameters] "
                              "memory_limit_mib)",
                              what, budget.limit_mib));
  if (estimate <= budget.warn_mib) return "";
  return fmt::format("{}, above the warning budget of {:.0f} MiB (--memory-warn-mib, pipeline.toml "
                     "[stages.mesh.parameters] memory_warn_mib)",
                     what, budget.warn_mib);
}

}  // namespace prostasim::meshing
