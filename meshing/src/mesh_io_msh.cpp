// gmsh MSH 4.1 through the gmsh C++ API: one discrete volume entity per organ, with a physical
// group whose tag is the organ id and whose name is the organ name.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <mutex>

#include <fmt/format.h>
#include <gmsh.h>

#include "gmsh_session.hpp"
#include "prostasim/meshing/mesh_io.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::meshing {
namespace fs = std::filesystem;

namespace detail {
namespace {
std::mutex& gmsh_mutex() {
  static std::mutex m;
  return m;
}
}  // namespace

GmshSession::GmshSession() : lock_(gmsh_mutex()) {
  gmsh::initialize(0, nullptr, false);
  gmsh::option::setNumber("General.Terminal", 0);
  gmsh::option::setNumber("General.Verbosity", std::getenv("PROSTASIM_GMSH_VERBOSE") ? 5 : 1);
}

GmshSession::~GmshSession() {
  try {
    gmsh::finalize();
  } catch (...) {
  }
}

std::string GmshSession::last_error() {
  std::string error;
  try {
    gmsh::logger::getLastError(error);
  } catch (...) {
  }
  return error;
}
}  // namespace detail

namespace {
constexpr int tetrahedron_type = 4;  // gmsh element type: 4-node tetrahedron
constexpr int triangle_type = 2;     // gmsh element type: 3-node triangle

// gmsh::write neither reports a failed write nor a failed close: on a full disk it left a
// truncated mesh. The written file is read back and must hold every node and tetrahedron.
void verify_written_mesh(const fs::path& target, const fs::path& written, std::size_t nodes,
                         std::size_t tets) {
  std::size_t nodes_read = 0, tets_read = 0;
  std::string problem;
  try {
    detail::GmshSession session;
    gmsh::open(written.string());
    std::vector<std::size_t> node_tags;
    std::vector<double> coords, parametric;
    gmsh::model::mesh::getNodes(node_tags, coords, parametric, -1, -1, false, false);
    nodes_read = node_tags.size();
    std::vector<int> types;
    std::vector<std::vector<std::size_t>> element_tags, element_nodes;
    gmsh::model::mesh::getElements(types, element_tags, element_nodes, 3, -1);
    for (const auto& tags : element_tags) tets_read += tags.size();
  } catch (const std::exception& e) {
    problem = fmt::format("{} {}", e.what(), detail::GmshSession::last_error());
  } catch (...) {
    problem = detail::GmshSession::last_error();
  }
  if (problem.empty() && nodes_read == nodes && tets_read == tets) return;
  std::error_code ec;
  const auto space = fs::space(written.parent_path().empty() ? fs::path(".") : written.parent_path(), ec);
  throw pipeline::InternalError(fmt::format(
      "cannot write {}: gmsh wrote an incomplete file ({} of {} nodes, {} of {} tetrahedra read "
      "back{}{}){}",
      target.string(), nodes_read, nodes, tets_read, tets, problem.empty() ? "" : "; ", problem,
      ec ? "" : fmt::format("; {} bytes free on its file system", space.available)));
}
}  // namespace

void write_mesh_msh(const fs::path& path, const TetMesh& mesh) { write_mesh_msh(path, mesh, {}); }

void write_mesh_msh(const fs::path& path, const TetMesh& mesh,
                    const std::map<std::string, std::vector<std::array<int, 3>>>& surface_groups) {
  PROSTASIM_CHECK(mesh.tet_organ.size() == mesh.tets.size(), pipeline::InternalError,
                  "write_mesh_msh: one organ id per tetrahedron expected");
  // Why the suffix: gmsh picks the format from the extension, so the temporary ends in ".msh".
  pipeline::AtomicFile file(path, path.extension().string());
  const fs::path& temp = file.temp_path();
  try {
    detail::GmshSession session;
    gmsh::model::add("prostasim");
    std::map<int, std::vector<std::size_t>> tets_of_organ;
    for (std::size_t t = 0; t < mesh.tets.size(); ++t) tets_of_organ[mesh.tet_organ[t]].push_back(t);
    PROSTASIM_CHECK(!tets_of_organ.empty(), pipeline::InternalError, "write_mesh_msh: the mesh is empty");
    for (const auto& [organ, tets] : tets_of_organ) {
      PROSTASIM_CHECK(organ > 0, pipeline::InternalError,
                      fmt::format("write_mesh_msh: organ id {} must be positive", organ));
      gmsh::model::addDiscreteEntity(3, organ);
    }
    // Nodes are classified on the first organ's volume; elements of every volume reference them
    // by tag (gmsh allows elements to use nodes classified on another entity).
    std::vector<std::size_t> node_tags(mesh.nodes.size());
    std::vector<double> coords(3 * mesh.nodes.size());
    for (std::size_t n = 0; n < mesh.nodes.size(); ++n) {
      node_tags[n] = n + 1;
      for (int a = 0; a < 3; ++a) coords[3 * n + a] = mesh.nodes[n][a];
    }
    gmsh::model::mesh::addNodes(3, tets_of_organ.begin()->first, node_tags, coords);
    for (const auto& [organ, tets] : tets_of_organ) {
      std::vector<std::size_t> element_tags, element_nodes;
      element_tags.reserve(tets.size());
      element_nodes.reserve(4 * tets.size());
      for (std::size_t t : tets) {
        element_tags.push_back(t + 1);  // element tag = tet index + 1: reading restores order
        for (int k = 0; k < 4; ++k) element_nodes.push_back(std::size_t(mesh.tets[t][k]) + 1);
      }
      gmsh::model::mesh::addElementsByType(organ, tetrahedron_type, element_tags, element_nodes);
      gmsh::model::addPhysicalGroup(3, {organ}, organ);
      const auto name = mesh.organ_names.find(organ);
      gmsh::model::setPhysicalName(
          3, organ, name == mesh.organ_names.end() ? fmt::format("organ_{}", organ) : name->second);
    }
    std::size_t next_element_tag = mesh.tets.size() + 1;
    int surface_tag = 0;
    for (const auto& [name, triangles] : surface_groups) {
      ++surface_tag;
      gmsh::model::addDiscreteEntity(2, surface_tag);
      std::vector<std::size_t> element_tags, element_nodes;
      element_tags.reserve(triangles.size());
      element_nodes.reserve(3 * triangles.size());
      for (const auto& t : triangles) {
        element_tags.push_back(next_element_tag++);
        for (int k = 0; k < 3; ++k) {
          PROSTASIM_CHECK(t[k] >= 0 && std::size_t(t[k]) < mesh.nodes.size(), pipeline::InternalError,
                          fmt::format("write_mesh_msh: surface group {} uses node {} of {}", name,
                                      t[k], mesh.nodes.size()));
          element_nodes.push_back(std::size_t(t[k]) + 1);
        }
      }
      gmsh::model::mesh::addElementsByType(surface_tag, triangle_type, element_tags, element_nodes);
      gmsh::model::addPhysicalGroup(2, {surface_tag}, surface_tag);
      gmsh::model::setPhysicalName(2, surface_tag, name);
    }
    gmsh::option::setNumber("Mesh.MshFileVersion", 4.1);
    gmsh::option::setNumber("Mesh.Binary", 0);
    gmsh::option::setNumber("Mesh.SaveAll", 0);
    gmsh::write(temp.string());
  } catch (const std::exception& e) {
    throw pipeline::InternalError(fmt::format("cannot write {}: {} {}", path.string(), e.what(),
                                    detail::GmshSession::last_error()));
  } catch (...) {
    throw pipeline::InternalError(fmt::format("cannot write {}: {}", path.string(),
                                    detail::GmshSession::last_error()));
  }
  verify_written_mesh(path, temp, mesh.nodes.size(), mesh.tets.size());
  file.commit();
}

namespace {
TetMesh read_mesh_msh_in_this_process(const fs::path& path) {
  TetMesh mesh;
  std::string problem;
  try {
    detail::GmshSession session;
    gmsh::open(path.string());
    std::vector<std::size_t> node_tags;
    std::vector<double> coords, parametric;
    gmsh::model::mesh::getNodes(node_tags, coords, parametric, -1, -1, false, false);
    PROSTASIM_CHECK(!node_tags.empty(), pipeline::InputError, fmt::format("{}: no nodes", path.string()));
    std::map<std::size_t, int> index_of_tag;
    std::vector<std::size_t> order(node_tags.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(),
              [&](std::size_t a, std::size_t b) { return node_tags[a] < node_tags[b]; });
    for (std::size_t i : order) {
      index_of_tag[node_tags[i]] = static_cast<int>(mesh.nodes.size());
      mesh.nodes.emplace_back(coords[3 * i], coords[3 * i + 1], coords[3 * i + 2]);
    }
    gmsh::vectorpair volumes;
    gmsh::model::getEntities(volumes, 3);
    std::vector<std::pair<std::size_t, std::pair<std::array<int, 4>, int>>> tagged;
    for (const auto& [dim, entity] : volumes) {
      std::vector<int> physicals;
      gmsh::model::getPhysicalGroupsForEntity(dim, entity, physicals);
      PROSTASIM_CHECK(physicals.size() == 1, pipeline::InputError,
                      fmt::format("{}: volume entity {} has {} physical groups; expected exactly "
                                  "one organ", path.string(), entity, physicals.size()));
      const int organ = physicals[0];
      std::string name;
      gmsh::model::getPhysicalName(3, organ, name);
      mesh.organ_names[organ] = name.empty() ? fmt::format("organ_{}", organ) : name;
      std::vector<int> types;
      std::vector<std::vector<std::size_t>> element_tags, element_nodes;
      gmsh::model::mesh::getElements(types, element_tags, element_nodes, 3, entity);
      for (std::size_t ty = 0; ty < types.size(); ++ty) {
        PROSTASIM_CHECK(types[ty] == tetrahedron_type, pipeline::InputError,
                        fmt::format("{}: element type {} in volume {}; only linear tetrahedra "
                                    "are supported", path.string(), types[ty], entity));
        for (std::size_t e = 0; e < element_tags[ty].size(); ++e) {
          std::array<int, 4> tet{};
          for (int k = 0; k < 4; ++k) {
            const auto it = index_of_tag.find(element_nodes[ty][4 * e + k]);
            PROSTASIM_CHECK(it != index_of_tag.end(), pipeline::InputError,
                            fmt::format("{}: element {} uses an unknown node", path.string(),
                                        element_tags[ty][e]));
            tet[k] = it->second;
          }
          tagged.push_back({element_tags[ty][e], {tet, organ}});
        }
      }
    }
    std::sort(tagged.begin(), tagged.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& [tag, tet] : tagged) {
      mesh.tets.push_back(tet.first);
      mesh.tet_organ.push_back(tet.second);
    }
    PROSTASIM_CHECK(!mesh.tets.empty(), pipeline::InputError,
                    fmt::format("{}: no tetrahedra in any volume", path.string()));
  } catch (const pipeline::InputError&) {
    throw;
  } catch (const std::exception& e) {
    problem = e.what();
  } catch (...) {
    problem = "gmsh could not read it";
  }
  if (!problem.empty())
    throw pipeline::InputError(fmt::format("{}: not a readable gmsh mesh: {} {}", path.string(), problem,
                                 detail::GmshSession::last_error()));
  return mesh;
}

// gmsh 4.8 corrupts memory on some malformed files and crashes, at once or at gmsh::finalize
// (a physical name of dimension 7 in $PhysicalNames, found by fuzz_msh). A crash inside the
// library must not take the stage down, and gmsh's parser is the only MSH parser we use: the whole
// read runs first in a child process (a copy of this one, so it goes the same way), and the file
// is refused when gmsh dies there. Costs one extra read of the file.
void require_gmsh_survives_reading(const fs::path& path) {
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) return;  // no child possible: read it directly, as before
  if (pid == 0) {
    // The kernel's default for a crash: not a sanitizer's or fuzzer's handler, which would
    // report the child's crash as the parent's.
    for (int signal_number : {SIGSEGV, SIGBUS, SIGILL, SIGFPE, SIGABRT}) ::signal(signal_number, SIG_DFL);
    const int null_fd = ::open("/dev/null", O_WRONLY);
    if (null_fd >= 0) {
      ::dup2(null_fd, 1);
      ::dup2(null_fd, 2);
    }
    try {
      (void)read_mesh_msh_in_this_process(path);
    } catch (...) {
    }
    ::_exit(0);  // no exit handlers: the parent does the real read
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw pipeline::InputError(fmt::format("{}: not a readable gmsh mesh: gmsh crashed reading it ({}); a "
                                 "damaged or foreign file",
                                 path.string(),
                                 WIFSIGNALED(status) ? fmt::format("signal {}", WTERMSIG(status))
                                                     : fmt::format("exit {}", WEXITSTATUS(status))));
  }
}
}  // namespace

TetMesh read_mesh_msh(const fs::path& path) {
  PROSTASIM_CHECK(fs::is_regular_file(path), pipeline::InputError,
                  fmt::format("{}: no such mesh file", path.string()));
  require_gmsh_survives_reading(path);
  return read_mesh_msh_in_this_process(path);
}

}  // namespace prostasim::meshing
