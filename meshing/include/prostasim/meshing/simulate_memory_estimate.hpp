#pragma once
// How much memory prostasim-simulate will need for a mesh, known before anything is simulated:
// the mesh stage estimates it from the node count and warns or refuses above a budget (a
// 590,000-tetrahedron mesh made the dynamic indentation peak at 16 GiB).
#include <string>

namespace prostasim::meshing {

// Peak resident memory of prostasim-simulate's dynamic indentation (the larger of its two
// tissue modes) in MiB, fitted to measurements on the phantom at several mesh sizes
// (docs/benchmarks/meshing.md, "Simulation memory"): a base plus a term growing like the
// Cholesky factor's fill, nodes^(4/3).
double simulate_peak_memory_estimate_mib(long long nodes);

struct SimulateMemoryBudget {
  double warn_mib = 4096;    // above: the stage warns (and meshes)
  double limit_mib = 16384;  // above: the stage refuses the mesh (bad input, exit 3)
};

// "" when the estimate is within the warning budget, else the warning text; throws InputError
// (naming `source`, the estimate, the budget's option and pipeline.toml key, and the
// target-count setting to lower) above the hard budget.
std::string check_simulate_memory(long long nodes, long long tets, const SimulateMemoryBudget& budget,
                                  const std::string& source);

}  // namespace prostasim::meshing
