// Where the condensed insertion's set-up time goes on a model: reading it, building the body,
// assembling K, factorising it, and the cost of a multi-right-hand-side response solve per
// column for batches of k nodes (3k columns) — the figures behind growing the responses on
// first use (docs/benchmarks/needle.md).
//   build-speed/bench/condensed_responses --model case/model/model.json [--repeats 3]

#include <algorithm>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "prostasim/fem/dof_map.hpp"
#include "prostasim/fem/system_assembler.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "prostasim/scenario/scenario_model.hpp"
#include "prostasim/pipeline/timing.hpp"

using namespace prostasim;
using namespace prostasim::fem;
using namespace prostasim::scenario;

namespace {
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Condensed tissue set-up costs"};
  std::string model_path;
  int repeats = 3;
  app.add_option("--model", model_path, "model.json from prostasim-materials")->required();
  app.add_option("--repeats", repeats, "repetitions (median)");
  CLI11_PARSE(app, argc, argv);

  pipeline::Stopwatch clock;
  double cpu = pipeline::process_cpu_seconds();
  const ScenarioModel model = read_scenario_model(model_path);
  fmt::print("read model        {:8.3f} s wall {:8.3f} s cpu ({} nodes, {} tets)\n", clock.seconds(),
             pipeline::process_cpu_seconds() - cpu, model.mesh.nodes.size(), model.mesh.tets.size());
  clock.reset();
  cpu = pipeline::process_cpu_seconds();
  auto body = model.make_body();
  fmt::print("build body        {:8.3f} s wall {:8.3f} s cpu\n", clock.seconds(), pipeline::process_cpu_seconds() - cpu);
  const DofMap dofs = DofMap::from_constrained_nodes(body->node_count(), model.fixed_nodes);
  clock.reset();
  cpu = pipeline::process_cpu_seconds();
  SystemAssembler assembler(*body, dofs);
  SparseMatrix K = assembler.make_matrix();
  assembler.assemble_stiffness(Eigen::VectorXd::Zero(body->dof_count()), K);
  fmt::print("assemble K        {:8.3f} s wall {:8.3f} s cpu ({} free DOFs)\n", clock.seconds(), pipeline::process_cpu_seconds() - cpu,
             dofs.free_count());
  auto factor = make_sparse_cholesky({CholeskyBackend::cholmod_supernodal, FillOrdering::metis, false});
  clock.reset();
  cpu = pipeline::process_cpu_seconds();
  if (!factor->factorise(K).ok()) return 1;
  fmt::print("factorise         {:8.3f} s wall {:8.3f} s cpu (analyse {:.3f} s, numeric {:.3f} s, nnz(L) {})\n",
             clock.seconds(), pipeline::process_cpu_seconds() - cpu, factor->info().analyse_seconds,
             factor->info().factorise_seconds, factor->info().factor_nonzeros);

  // Unit forces at free DOFs spread over the mesh.
  const int free = dofs.free_count();
  for (int k : {1, 2, 4, 8, 16, 32, 64, 128, 256, 512}) {
    const int cols = 3 * k;
    if (cols > free) break;
    Eigen::MatrixXd B = Eigen::MatrixXd::Zero(free, cols);
    for (int j = 0; j < cols; ++j) B((static_cast<long long>(j) * 7919) % free, j) = 1.0;
    std::vector<double> wall, cpus;
    for (int r = 0; r < repeats; ++r) {
      Eigen::MatrixXd X;
      clock.reset();
      cpu = pipeline::process_cpu_seconds();
      factor->solve(B, X);
      wall.push_back(clock.seconds());
      cpus.push_back(pipeline::process_cpu_seconds() - cpu);
    }
    fmt::print("solve {:4d} nodes ({:5d} columns) {:8.4f} s wall {:8.4f} s cpu: {:6.2f} ms per column\n", k, cols,
               median(wall), median(cpus), 1e3 * median(wall) / cols);
  }
  fmt::print("peak memory {:.0f} MiB\n", pipeline::peak_memory_mib());
  return 0;
}
