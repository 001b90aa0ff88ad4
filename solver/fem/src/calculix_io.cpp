#include "prostasim/fem/calculix_io.hpp"

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>

#include <fmt/format.h>

#include "prostasim/fem/neo_hookean_element.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/timing.hpp"

namespace prostasim::fem {

void write_calculix_static_inp(const std::filesystem::path& path, const meshing::TetMesh& mesh,
                               const std::map<int, Material>& materials,
                               const DirichletBoundary& boundary, const CalculixDeckOptions& options) {
  bool nlgeom = options.nlgeom;
  for (const auto& [organ, material] : materials) {
    const ElementFormulation law = material.law.value_or(options.default_law);
    if (law == ElementFormulation::corotational)
      throw pipeline::InputError(fmt::format("{}: organ {} is corotational, which CalculiX has no material for "
                                   "(write it as linear or neo_hookean)", path.string(), organ));
    nlgeom = nlgeom || law == ElementFormulation::neo_hookean;
  }
  std::string out;
  out += fmt::format("*HEADING\nProstaSim {} static peer problem (units mm, mN, kPa)\n",
                     nlgeom ? "geometrically nonlinear" : "linear");
  out += "*NODE, NSET=NALL\n";
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n)
    out += fmt::format("{}, {:.17g}, {:.17g}, {:.17g}\n", n + 1, mesh.nodes[n].x(),
                       mesh.nodes[n].y(), mesh.nodes[n].z());
  std::set<int> used_nodes;
  for (const auto& [organ, material] : materials) {
    const std::string name = "O" + std::to_string(organ);
    std::string elements;
    for (std::size_t t = 0; t < mesh.tets.size(); ++t) {
      if (mesh.tet_organ[t] != organ) continue;
      const auto& tet = mesh.tets[t];
      elements += fmt::format("{}, {}, {}, {}, {}\n", t + 1, tet[0] + 1, tet[1] + 1, tet[2] + 1,
                              tet[3] + 1);
      used_nodes.insert(tet.begin(), tet.end());
    }
    if (elements.empty()) continue;
    out += "*ELEMENT, TYPE=C3D4, ELSET=E" + name + "\n" + elements;
    out += "*MATERIAL, NAME=M" + name + "\n";
    if (material.law.value_or(options.default_law) == ElementFormulation::neo_hookean) {
      const auto p = NeoHookeanParameters::from_young_poisson(material.young_modulus_kpa, material.poisson_ratio);
      out += fmt::format("*HYPERELASTIC, NEO HOOKE\n{:.17g}, {:.17g}\n", p.c10_kpa(), p.d1_per_kpa());
    } else {
      out += fmt::format("*ELASTIC\n{:.17g}, {:.17g}\n", material.young_modulus_kpa, material.poisson_ratio);
    }
    out += "*SOLID SECTION, ELSET=E" + name + ", MATERIAL=M" + name + "\n";
  }
  out += "*BOUNDARY\n";
  for (int n : boundary.fixed_nodes)
    if (used_nodes.count(n)) out += fmt::format("{}, 1, 3, 0.0\n", n + 1);
  for (const auto& [n, value] : boundary.prescribed)
    if (used_nodes.count(n))
      for (int i = 0; i < 3; ++i) out += fmt::format("{}, {}, {}, {:.17g}\n", n + 1, i + 1, i + 1, value[i]);
  if (nlgeom) {
    PROSTASIM_CHECK(options.increments >= 1, pipeline::UsageError, "CalculiX deck: at least one increment");
    const double increment = 1.0 / options.increments;
    // Fixed increments (DIRECT): the same load path every run, no automatic cut-backs to differ.
    out += fmt::format("*STEP, NLGEOM, INC={}\n*STATIC, DIRECT\n{:.17g}, 1.0\n", options.increments + 1, increment);
    out += fmt::format("*CONTROLS, PARAMETERS=FIELD\n{:.3g}, {:.3g}, 0., 0., 0.02, 1.e-5, 1.e-3, 1.e-8\n",
                       options.residual_tolerance, options.residual_tolerance);
  } else {
    out += "*STEP\n*STATIC\n";
  }
  out += "*NODE PRINT, NSET=NALL\nU\n*NODE FILE\nU\n*END STEP\n";
  pipeline::write_text_atomic(path, out);
}

Eigen::VectorXd read_calculix_dat_displacements(const std::filesystem::path& path, int node_count) {
  std::ifstream in(path);
  if (!in) throw pipeline::InputError("cannot read CalculiX output " + path.string());
  Eigen::VectorXd u = Eigen::VectorXd::Zero(3 * node_count);
  std::string line;
  bool in_block = false, found = false;
  while (std::getline(in, line)) {
    if (line.find("displacements") != std::string::npos) {
      in_block = true;
      found = true;
      continue;
    }
    if (!in_block) continue;
    std::istringstream fields(line);
    long node = 0;
    double x = 0, y = 0, z = 0;
    if (!(fields >> node >> x >> y >> z)) {
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;  // blank line
      in_block = false;
      continue;
    }
    if (node < 1 || node > node_count)
      throw pipeline::InputError(path.string() + ": node " + std::to_string(node) + " outside the mesh");
    u.segment<3>(3 * (node - 1)) << x, y, z;
  }
  if (!found) throw pipeline::InputError(path.string() + ": no displacement block (did ccx fail?)");
  return u;
}

CalculixRun run_calculix(const std::filesystem::path& inp_path) {
  CalculixRun run;
  const auto folder = std::filesystem::absolute(inp_path).parent_path();
  run.log = folder / (inp_path.stem().string() + ".ccx.log");
  const std::string command = "cd '" + folder.string() + "' && ccx -i '" +
                              inp_path.stem().string() + "' > '" + run.log.string() + "' 2>&1";
  pipeline::Stopwatch clock;
  const int status = std::system(command.c_str());
  run.seconds = clock.seconds();
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

}  // namespace prostasim::fem
