// Benchmark: the needle inserted into a rigid medium along its bevel path (standalone
// coupling: beam Newton iterations with sliding and tip constraints). Prints wall time, steps
// per second and peak memory for the study's schedule (60 mm at 1 mm/s, 1 s steps) and at the
// interactive rate (10 ms steps).
//   build/bench/needle_stiff_medium [--depth-mm 60] [--length-mm 80] [--kappa-per-mm 0.005]
#include <cstdio>
#include <vector>

#include <CLI/CLI.hpp>

#include "needle_stiff_medium.hpp"
#include "prostasim/needle/beam_element.hpp"
#include "prostasim/pipeline/stage.hpp"

using namespace prostasim;

int main(int argc, char** argv) {
  CLI::App app("needle insertion into a rigid medium: timing");
  double depth_mm = 60.0, length_mm = 80.0, kappa = 0.005, element_mm = 2.0;
  std::vector<double> steps_s{1.0, 0.1, 0.01};
  app.add_option("--depth-mm", depth_mm, "insertion depth");
  app.add_option("--length-mm", length_mm, "needle length");
  app.add_option("--element-mm", element_mm, "beam element length");
  app.add_option("--kappa-per-mm", kappa, "bevel path curvature");
  app.add_option("--steps-s", steps_s, "time steps to time (1 mm/s)");
  CLI11_PARSE(app, argc, argv);

  needle::NeedleParameters p;
  p.length_mm = length_mm;
  p.element_length_mm = element_mm;
  const Eigen::Vector3d guide(0.0, 0.0, 0.0), axis(0.0, 0.0, 1.0), side(1.0, 0.0, 0.0);
  std::printf("needle %.0f mm, %d elements, kappa %.4f /mm, depth %.0f mm at 1 mm/s\n", length_mm,
              needle::needle_element_count(p), kappa, depth_mm);
  std::printf("%10s %8s %10s %12s %10s %14s %14s\n", "step_s", "steps", "wall_s", "steps_per_s",
              "newton", "max_gap_mm", "tip_offset_mm");
  for (double dt : steps_s) {
    prostasim::testing::NeedleInStiffMedium sim(p, guide, axis, side, guide + length_mm * axis, kappa);
    const int steps = static_cast<int>(depth_mm / dt + 0.5);
    prostasim::pipeline::Stopwatch watch;
    long newton = 0;
    double worst_gap = 0.0;
    for (int k = 0; k < steps; ++k) {
      const prostasim::testing::InsertionStepReport r = sim.step(dt * 1.0);
      if (!r.converged) {
        std::fprintf(stderr, "step %d: %s\n", k, r.message.c_str());
        return 1;
      }
      newton += r.iterations;
      worst_gap = std::max(worst_gap, r.max_constraint_residual_mm);
    }
    const double wall = watch.seconds();
    const Eigen::Vector3d tip = sim.needle().tip_position();
    std::printf("%10.3f %8d %10.3f %12.1f %10.2f %14.2e %14.6f\n", dt, steps, wall, steps / wall,
                static_cast<double>(newton) / steps, worst_gap, std::hypot(tip.x(), tip.y()));
  }
  std::printf("peak memory %.1f MiB\n", prostasim::pipeline::peak_memory_mib());
  return 0;
}
