#include "prostasim/fem/calculix_io.hpp"

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>
#include <vector>

#include <Eigen/Eigenvalues>
#include <fmt/format.h>

#include "prostasim/fem/neo_hookean_element.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/timing.hpp"

namespace prostasim::fem {

namespace {

// The model part of a deck: nodes, the soft organs' C3D4 elements, materials and sections.
// Returns whether an organ is neo-Hookean (NLGEOM then) and fills used_nodes.
bool write_calculix_model(std::string& out, const std::filesystem::path& path, const meshing::TetMesh& mesh,
                          const std::map<int, Material>& materials, const CalculixDeckOptions& options,
                          std::set<int>& used_nodes) {
  bool nlgeom = options.nlgeom;
  for (const auto& [organ, material] : materials) {
    const ElementFormulation law = material.law.value_or(options.default_law);
    if (law == ElementFormulation::corotational)
      throw pipeline::InputError(fmt::format("{}: organ {} is corotational, which CalculiX has no material for "
                                   "(write it as linear or neo_hookean)", path.string(), organ));
    nlgeom = nlgeom || law == ElementFormulation::neo_hookean;
  }
  out += fmt::format("*HEADING\nProstaSim {} static peer problem (units mm, mN, kPa)\n",
                     nlgeom ? "geometrically nonlinear" : "linear");
  out += "*NODE, NSET=NALL\n";
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n)
    out += fmt::format("{}, {:.17g}, {:.17g}, {:.17g}\n", n + 1, mesh.nodes[n].x(),
                       mesh.nodes[n].y(), mesh.nodes[n].z());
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
  return nlgeom;
}

std::string calculix_controls(const CalculixDeckOptions& options) {
  return fmt::format("*CONTROLS, PARAMETERS=FIELD\n{:.3g}, {:.3g}, 0., 0., 0.02, 1.e-5, 1.e-3, 1.e-8\n",
                     options.residual_tolerance, options.residual_tolerance);
}

void write_node_set(std::string& out, const std::string& name, const std::vector<int>& nodes) {
  out += "*NSET, NSET=" + name + "\n";
  for (std::size_t i = 0; i < nodes.size(); ++i)
    out += fmt::format("{}{}", nodes[i] + 1, (i + 1) % 16 == 0 || i + 1 == nodes.size() ? "\n" : ", ");
}

// Penalty springs as SPRING1 elements, one per positive eigenvalue of K, each along its
// eigenvector (write_calculix_history_inp says why not SPRINGA); returns how many elements
// (numbered after the mesh's tetrahedra).
int write_calculix_springs(std::string& out, const std::filesystem::path& path, const meshing::TetMesh& mesh,
                           const std::set<int>& used_nodes, const std::vector<NodeSpring>& springs) {
  int elements = 0;
  for (const NodeSpring& spring : springs) {
    PROSTASIM_CHECK(used_nodes.count(spring.node), pipeline::InputError,
                    fmt::format("{}: spring node {} is not a node of a soft tetrahedron", path.string(), spring.node));
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(0.5 * (spring.stiffness + spring.stiffness.transpose()));
    const double largest = eigen.eigenvalues().cwiseAbs().maxCoeff();
    // The node's own rectangular system: local x and y along the first two eigenvectors, so local
    // dof i + 1 is eigenvector i (the third up to its sign, which a spring does not see). Numbers
    // in 14 significant digits (ccx reads a field's first 20 characters), always with a decimal
    // point: ccx 2.20 refuses a stiffness written as an integer ("*SPRING card without data").
    const Eigen::Matrix3d& v = eigen.eigenvectors();
    const std::string orientation = fmt::format("OS{}", mesh.tets.size() + elements + 1);
    bool oriented = false;
    for (int i = 0; i < 3; ++i) {
      const double k = eigen.eigenvalues()[i];
      if (k <= 1e-12 * largest) continue;
      PROSTASIM_CHECK(k > 0.0, pipeline::InputError, fmt::format("{}: spring on node {} is not positive", path.string(), spring.node));
      if (!oriented) {
        out += fmt::format("*ORIENTATION, NAME={}, SYSTEM=RECTANGULAR\n{:#.14g}, {:#.14g}, {:#.14g}, {:#.14g}, {:#.14g}, {:#.14g}\n",
                           orientation, v(0, 0), v(1, 0), v(2, 0), v(0, 1), v(1, 1), v(2, 1));
        oriented = true;
      }
      const long element = static_cast<long>(mesh.tets.size()) + elements + 1;
      out += fmt::format("*ELEMENT, TYPE=SPRING1, ELSET=S{0}\n{0}, {1}\n*SPRING, ELSET=S{0}, ORIENTATION={2}\n{3}\n{4:#.14g}\n",
                         element, spring.node + 1, orientation, i + 1, k);
      ++elements;
    }
  }
  return elements;
}

}  // namespace

void write_calculix_static_inp(const std::filesystem::path& path, const meshing::TetMesh& mesh,
                               const std::map<int, Material>& materials,
                               const DirichletBoundary& boundary, const CalculixDeckOptions& options) {
  std::string out;
  std::set<int> used_nodes;
  const bool nlgeom = write_calculix_model(out, path, mesh, materials, options, used_nodes);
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
    out += calculix_controls(options);
  } else {
    out += "*STEP\n*STATIC\n";
  }
  out += "*NODE PRINT, NSET=NALL\nU\n*NODE FILE\nU\n*END STEP\n";
  pipeline::write_text_atomic(path, out);
}

void write_calculix_history_inp(const std::filesystem::path& path, const meshing::TetMesh& mesh,
                                const std::map<int, Material>& materials, const CalculixHistory& history,
                                const CalculixDeckOptions& options) {
  PROSTASIM_CHECK(options.increments >= 1, pipeline::UsageError, "CalculiX deck: at least one increment per step");
  PROSTASIM_CHECK(!history.driven_nodes.empty() && !history.output_nodes.empty(), pipeline::InputError,
                  fmt::format("{}: a CalculiX history needs driven and output nodes", path.string()));
  std::string out;
  std::set<int> used_nodes;
  const bool nlgeom = write_calculix_model(out, path, mesh, materials, options, used_nodes);
  for (const std::vector<int>* set : {&history.driven_nodes, &history.output_nodes})
    for (int n : *set)
      PROSTASIM_CHECK(used_nodes.count(n), pipeline::InputError,
                      fmt::format("{}: node {} is not a node of a soft tetrahedron", path.string(), n));
  write_calculix_springs(out, path, mesh, used_nodes, history.springs);
  write_node_set(out, "NDRIVEN", history.driven_nodes);
  write_node_set(out, "NOUT", history.output_nodes);
  out += "*BOUNDARY\n";
  for (int n : history.fixed_nodes)
    if (used_nodes.count(n)) out += fmt::format("{}, 1, 3, 0.0\n", n + 1);
  const double increment = 1.0 / options.increments;
  PROSTASIM_CHECK(history.driven_from_step.empty() || history.driven_from_step.size() == history.driven_nodes.size(),
                  pipeline::InternalError, "CalculiX history: one first step per driven node");
  for (std::size_t step = 0; step < history.driven_displacement_mm.size(); ++step) {
    const auto& values = history.driven_displacement_mm[step];
    PROSTASIM_CHECK(values.size() == history.driven_nodes.size(), pipeline::InternalError,
                    "CalculiX history: one value per driven node and step");
    // Each step ramps the driven nodes from the previous step's values to these. Automatic
    // increments from 1 / increments down (cut-backs are ccx's, deterministic for one deck).
    if (nlgeom)
      out += fmt::format("*STEP, NLGEOM, INC={}\n*STATIC\n{:.17g}, 1.0, {:.17g}, {:.17g}\n", 100 * options.increments,
                         increment, 1e-3 * increment, increment);
    else
      out += "*STEP\n*STATIC\n";
    out += "*BOUNDARY\n";
    for (std::size_t i = 0; i < values.size(); ++i)
      for (int a = 0; a < 3; ++a)
        if (history.driven_from_step.empty() || history.driven_from_step[i] <= static_cast<int>(step))
        out += fmt::format("{}, {}, {}, {:.17g}\n", history.driven_nodes[i] + 1, a + 1, a + 1, values[i][a]);
    if (nlgeom) out += calculix_controls(options);
    out += "*NODE PRINT, NSET=NOUT\nU\n*NODE PRINT, NSET=NDRIVEN, TOTALS=ONLY\nRF\n*END STEP\n";
  }
  pipeline::write_text_atomic(path, out);
}

CalculixPointIds write_calculix_contact_history_inp(const std::filesystem::path& path, const meshing::TetMesh& mesh,
                                                    const std::map<int, Material>& materials,
                                                    const CalculixContactHistory& history,
                                                    const CalculixDeckOptions& options) {
  PROSTASIM_CHECK(options.increments >= 1, pipeline::UsageError, "CalculiX deck: at least one increment per step");
  PROSTASIM_CHECK(!history.slave_points.empty() && !history.slave_facets.empty() && !history.body_wedges.empty() &&
                      !history.output_nodes.empty() && !history.body_displacement_mm.empty(),
                  pipeline::InputError,
                  fmt::format("{}: a CalculiX contact history needs contact points, a body, output nodes and steps",
                              path.string()));
  PROSTASIM_CHECK(history.penalty_kpa_per_mm > 0.0 && history.tension_kpa > 0.0, pipeline::InputError,
                  fmt::format("{}: the contact penalty and tension must be positive", path.string()));
  // Every number of this deck's own cards in 14 significant digits: ccx reads a field's first 20
  // characters (an exponent cut off there would change the value).
  std::string out;
  std::set<int> used_nodes;
  const bool nlgeom = write_calculix_model(out, path, mesh, materials, options, used_nodes);
  for (int n : history.output_nodes)
    PROSTASIM_CHECK(used_nodes.count(n), pipeline::InputError,
                    fmt::format("{}: node {} is not a node of a soft tetrahedron", path.string(), n));
  const int spring_elements = write_calculix_springs(out, path, mesh, used_nodes, history.springs);
  // Numbering after the mesh's nodes and after its tetrahedra and the springs: the contact
  // points, then the body.
  const long first_point = static_cast<long>(mesh.nodes.size()) + 1;
  const long first_body = first_point + static_cast<long>(history.slave_points.size());
  const long first_wedge = static_cast<long>(mesh.tets.size()) + spring_elements + 1;
  const long first_facet = first_wedge + static_cast<long>(history.body_wedges.size());
  std::vector<Eigen::Vector3d> point_mm;
  out += "*NODE, NSET=NPOINT\n";
  for (std::size_t i = 0; i < history.slave_points.size(); ++i) {
    const CalculixContactPoint& p = history.slave_points[i];
    PROSTASIM_CHECK(!p.nodes.empty() && p.nodes.size() <= 3 && p.nodes.size() == p.weights.size(),
                    pipeline::InputError, fmt::format("{}: contact point {} needs 1 to 3 nodes and their weights",
                                                      path.string(), i));
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    for (std::size_t a = 0; a < p.nodes.size(); ++a) {
      PROSTASIM_CHECK(used_nodes.count(p.nodes[a]), pipeline::InputError,
                      fmt::format("{}: contact point {} lies on node {}, which is not a node of a soft tetrahedron",
                                  path.string(), i, p.nodes[a]));
      x += p.weights[a] * mesh.nodes[p.nodes[a]];
    }
    if (p.position_mm) x = *p.position_mm;
    out += fmt::format("{}, {:.14g}, {:.14g}, {:.14g}\n", first_point + static_cast<long>(i), x.x(), x.y(), x.z());
    point_mm.push_back(x);
  }
  out += "*NODE, NSET=NBODY\n";
  for (std::size_t i = 0; i < history.body_nodes_mm.size(); ++i) {
    const Eigen::Vector3d& x = history.body_nodes_mm[i];
    out += fmt::format("{}, {:.14g}, {:.14g}, {:.14g}\n", first_body + static_cast<long>(i), x.x(), x.y(), x.z());
  }
  out += "*ELEMENT, TYPE=C3D15, ELSET=EBODY\n";
  for (std::size_t e = 0; e < history.body_wedges.size(); ++e) {
    // 15 nodes: the element continues on a second line (ccx reads lines of at most 132 characters).
    out += fmt::format("{}", first_wedge + static_cast<long>(e));
    for (std::size_t a = 0; a < history.body_wedges[e].size(); ++a) {
      const int n = history.body_wedges[e][a];
      PROSTASIM_CHECK(n >= 0 && n < static_cast<int>(history.body_nodes_mm.size()), pipeline::InternalError,
                      "CalculiX contact history: a body wedge names a node it does not have");
      out += fmt::format("{}{}", a == 10 ? ",\n" : ", ", first_body + n);
    }
    out += "\n";
  }
  // The body is prescribed in every node: its material only has to exist.
  out += "*MATERIAL, NAME=MBODY\n*ELASTIC\n1e6, 0.3\n*SOLID SECTION, ELSET=EBODY, MATERIAL=MBODY\n";
  // The slave facets' tetrahedra, positively oriented so that face S1 (nodes 1-3-2) faces out.
  out += "*ELEMENT, TYPE=C3D4, ELSET=ESLAVE\n";
  for (std::size_t e = 0; e < history.slave_facets.size(); ++e) {
    const CalculixSlaveFacet& f = history.slave_facets[e];
    std::array<int, 3> q = f.points;
    for (int i : q)
      PROSTASIM_CHECK(i >= 0 && i < static_cast<int>(point_mm.size()), pipeline::InternalError,
                      "CalculiX contact history: a slave facet names a point it does not have");
    PROSTASIM_CHECK(used_nodes.count(f.behind_node), pipeline::InputError,
                    fmt::format("{}: slave facet {} lies on node {}, which is not a node of a soft tetrahedron",
                                path.string(), e, f.behind_node));
    const Eigen::Vector3d& a = point_mm[static_cast<std::size_t>(q[0])];
    const Eigen::Matrix3d edges = (Eigen::Matrix3d() << point_mm[static_cast<std::size_t>(q[1])] - a,
                                   point_mm[static_cast<std::size_t>(q[2])] - a, mesh.nodes[f.behind_node] - a)
                                      .finished();
    if (edges.determinant() < 0.0) std::swap(q[1], q[2]);
    out += fmt::format("{}, {}, {}, {}, {}\n", first_facet + static_cast<long>(e), first_point + q[0],
                       first_point + q[1], first_point + q[2], f.behind_node + 1);
  }
  out += "*MATERIAL, NAME=MSLAVE\n*ELASTIC\n1e-6, 0.0\n*SOLID SECTION, ELSET=ESLAVE, MATERIAL=MSLAVE\n";
  // Each point follows its tissue nodes: u_point - sum w u_node = 0 (the point is the dependent).
  for (std::size_t i = 0; i < history.slave_points.size(); ++i) {
    const CalculixContactPoint& p = history.slave_points[i];
    for (int d = 1; d <= 3; ++d) {
      out += fmt::format("*EQUATION\n{}\n{}, {}, 1.0", p.nodes.size() + 1, first_point + static_cast<long>(i), d);
      for (std::size_t a = 0; a < p.nodes.size(); ++a) out += fmt::format(", {}, {}, {:.14g}", p.nodes[a] + 1, d, -p.weights[a]);
      out += "\n";
    }
  }
  write_node_set(out, "NOUT", history.output_nodes);
  out += "*SURFACE, NAME=SPOINT, TYPE=ELEMENT\nESLAVE, S1\n*SURFACE, NAME=SBODY, TYPE=ELEMENT\nEBODY, S2\n";
  out += fmt::format("*SURFACE INTERACTION, NAME=IBODY\n*SURFACE BEHAVIOR, PRESSURE-OVERCLOSURE=LINEAR\n{:.14g}, {:.14g}, {:.14g}\n",
                     history.penalty_kpa_per_mm, history.tension_kpa, history.spring_clearance_factor);
  out += fmt::format("*CONTACT PAIR, INTERACTION=IBODY, TYPE=NODE TO SURFACE{}\nSPOINT, SBODY\n",
                     history.small_sliding ? ", SMALL SLIDING" : "");
  out += "*BOUNDARY\n";
  for (int n : history.fixed_nodes)
    if (used_nodes.count(n)) out += fmt::format("{}, 1, 3, 0.0\n", n + 1);
  const double increment = 1.0 / options.increments;
  for (const Eigen::Vector3d& u : history.body_displacement_mm) {
    // Contact makes every step iterative (the linear law too): automatic increments from
    // 1 / increments down, cut-backs ccx's own (deterministic for one deck).
    out += fmt::format("*STEP{}, INC={}\n*STATIC\n{:.14g}, 1.0, {:.14g}, {:.14g}\n", nlgeom ? ", NLGEOM" : "",
                       100 * options.increments, increment, 1e-3 * increment, increment);
    out += "*BOUNDARY\n";
    for (int a = 0; a < 3; ++a) out += fmt::format("NBODY, {0}, {0}, {1:.17g}\n", a + 1, u[a]);
    // Contact converges linearly near the end (a point at the spring's kink): looser criteria
    // than the driven deck's (the residual 1e-5 of the average force, the last correction 1e-4 of
    // the increment) and up to 30 iterations before ccx cuts the increment back (its default
    // judges convergence too slow after 8 and cut back until it gave up at 10 mm).
    out += fmt::format("*CONTROLS, PARAMETERS=TIME INCREMENTATION\n4, 16, 9, 30, 10, 4, 0, 5\n"
                       "*CONTROLS, PARAMETERS=FIELD\n{:.3g}, {:.3g}, 0., 0., 0.02, 1.e-5, 1.e-3, 1.e-8\n",
                       history.residual_tolerance, history.correction_tolerance);
    out += "*NODE PRINT, NSET=NOUT\nU\n*NODE PRINT, NSET=NPOINT\nU\n*NODE PRINT, NSET=NBODY, TOTALS=ONLY\nRF\n*END STEP\n";
  }
  pipeline::write_text_atomic(path, out);
  return {first_point, static_cast<int>(history.slave_points.size())};
}

std::vector<CalculixStepOutput> read_calculix_history_dat(const std::filesystem::path& path,
                                                          const std::vector<int>& output_nodes, int steps,
                                                          const CalculixPointIds& points) {
  std::ifstream in(path);
  if (!in) throw pipeline::InputError("cannot read CalculiX output " + path.string());
  std::map<long, std::size_t> slot;
  for (std::size_t i = 0; i < output_nodes.size(); ++i) slot[output_nodes[i] + 1] = i;
  // Every increment prints a block; a step's answer is its last one (total time = step number).
  std::map<int, CalculixStepOutput> by_step;
  CalculixStepOutput current;
  enum class Block { none, displacement, point, force } block = Block::none;
  const std::string force_header =
      std::string("total force (fx,fy,fz) for set ") + (points.count > 0 ? "NBODY" : "NDRIVEN");
  std::string line;
  auto block_time = [&](const std::string& l) {
    const auto at = l.rfind("time");
    return std::stod(l.substr(at + 4));
  };
  while (std::getline(in, line)) {
    if (line.find("displacements (vx,vy,vz) for set NOUT") != std::string::npos) {
      current = {};
      current.time = block_time(line);
      current.displacement_mm.assign(output_nodes.size(), Eigen::Vector3d::Constant(std::nan("")));
      current.point_displacement_mm.assign(static_cast<std::size_t>(points.count), Eigen::Vector3d::Constant(std::nan("")));
      block = Block::displacement;
      continue;
    }
    if (points.count > 0 && line.find("displacements (vx,vy,vz) for set NPOINT") != std::string::npos) {
      PROSTASIM_CHECK(std::abs(block_time(line) - current.time) < 1e-9, pipeline::InputError,
                      fmt::format("{}: a contact point block without its displacements", path.string()));
      block = Block::point;
      continue;
    }
    if (line.find(force_header) != std::string::npos) {
      PROSTASIM_CHECK(std::abs(block_time(line) - current.time) < 1e-9, pipeline::InputError,
                      fmt::format("{}: a force block without its displacements", path.string()));
      block = Block::force;
      continue;
    }
    std::istringstream fields(line);
    if (block == Block::displacement) {
      long node = 0;
      double x = 0, y = 0, z = 0;
      if (!(fields >> node >> x >> y >> z)) continue;  // blank line
      const auto it = slot.find(node);
      PROSTASIM_CHECK(it != slot.end(), pipeline::InputError, fmt::format("{}: node {} is not an output node", path.string(), node));
      current.displacement_mm[it->second] << x, y, z;
    } else if (block == Block::point) {
      long node = 0;
      double x = 0, y = 0, z = 0;
      if (!(fields >> node >> x >> y >> z)) continue;
      const long i = node - points.first;
      PROSTASIM_CHECK(i >= 0 && i < points.count, pipeline::InputError,
                      fmt::format("{}: node {} is not a contact point", path.string(), node));
      current.point_displacement_mm[static_cast<std::size_t>(i)] << x, y, z;
    } else if (block == Block::force) {
      double x = 0, y = 0, z = 0;
      if (!(fields >> x >> y >> z)) continue;
      current.total_reaction_mN << x, y, z;
      block = Block::none;
      const int step = static_cast<int>(std::ceil(current.time - 1e-6));
      by_step[step] = current;
    }
  }
  std::vector<CalculixStepOutput> result;
  for (int k = 1; k <= steps; ++k) {
    const auto it = by_step.find(k);
    PROSTASIM_CHECK(it != by_step.end() && std::abs(it->second.time - k) < 1e-6, pipeline::InputError,
                    fmt::format("{}: no converged answer for step {} of {} (did ccx stop?)", path.string(), k, steps));
    for (const auto* set : {&it->second.displacement_mm, &it->second.point_displacement_mm})
      for (const auto& u : *set)
        PROSTASIM_CHECK(u.allFinite(), pipeline::InputError, fmt::format("{}: step {} lacks an output node", path.string(), k));
    result.push_back(it->second);
  }
  return result;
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

CalculixRun run_calculix(const std::filesystem::path& inp_path, int threads) {
  CalculixRun run;
  const auto folder = std::filesystem::absolute(inp_path).parent_path();
  run.log = folder / (inp_path.stem().string() + ".ccx.log");
  const std::string environment =
      threads > 0 ? fmt::format("OMP_NUM_THREADS={0} CCX_NPROC_EQUATION_SOLVER={0} ", threads) : std::string();
  const std::string command = "cd '" + folder.string() + "' && " + environment + "ccx -i '" +
                              inp_path.stem().string() + "' > '" + run.log.string() + "' 2>&1";
  pipeline::Stopwatch clock;
  const int status = std::system(command.c_str());
  run.seconds = clock.seconds();
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

}  // namespace prostasim::fem
