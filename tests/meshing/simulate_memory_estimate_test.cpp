// The simulation memory estimate against the peak RSS measured on the phantom, and the budget's
// warning and refusal naming the settings.
#include <gtest/gtest.h>

#include "error_message.hpp"
#include "prostasim/meshing/simulate_memory_estimate.hpp"

using namespace prostasim;

TEST(SimulateMemoryEstimate, WithinFivePercentOfThePeaksMeasuredOnThePhantom) {
  // prostasim-simulate --mode dynamic, indentation, peak RSS (getrusage / time -v), this machine:
  // the phantom meshed to 12,000, 35,000 and 70,000 tetrahedra (docs/benchmarks/meshing.md).
  const std::pair<long long, double> measured[] = {{2668, 167.3}, {7924, 630.0}, {13185, 1206.5}};
  for (const auto& [nodes, mib] : measured)
    EXPECT_NEAR(meshing::simulate_peak_memory_estimate_mib(nodes) / mib, 1.0, 0.05) << nodes;
  // Grows faster than the node count (the factor's fill), never shrinks.
  EXPECT_GT(meshing::simulate_peak_memory_estimate_mib(100000), 10 * meshing::simulate_peak_memory_estimate_mib(10000));
}

TEST(SimulateMemoryEstimate, WarnsAboveTheWarningBudgetAndRefusesAboveTheHardOne) {
  meshing::SimulateMemoryBudget budget;
  budget.warn_mib = 500;
  budget.limit_mib = 1000;
  EXPECT_EQ(meshing::check_simulate_memory(2668, 12000, budget, "labels.nii.gz"), "");
  const std::string warning = meshing::check_simulate_memory(7924, 35000, budget, "labels.nii.gz");
  EXPECT_NE(warning.find("memory_warn_mib"), std::string::npos) << warning;
  EXPECT_NE(warning.find("--memory-warn-mib"), std::string::npos) << warning;
  const std::string refusal = prostasim::testing::input_error_message(
      [&] { meshing::check_simulate_memory(13185, 70000, budget, "labels.nii.gz"); });
  for (const char* word : {"labels.nii.gz", "13185 nodes", "--memory-limit-mib", "memory_limit_mib",
                           "target_tets", "1000 MiB"})
    EXPECT_NE(refusal.find(word), std::string::npos) << word << " in: " << refusal;
}
