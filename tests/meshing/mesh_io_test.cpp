// MSH / VTU / node-set files, checked by independent readers: the gmsh CLI and Python API,
// meshio, Python's XML parser.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <algorithm>
#include <map>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "prostasim/meshing/mesh_io.hpp"
#include "prostasim/meshing/volume_mesher.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "synthetic_labels.hpp"

using namespace prostasim;
namespace fs = std::filesystem;

namespace {

const meshing::TetMesh& small_mesh() {
  static const meshing::TetMesh mesh = [] {
    meshing::MeshSettings s;
    s.criteria.cell_size_mm = 9.0;
    // A mirrored affine: the written files must still hold positively oriented tetrahedra.
    const Eigen::Matrix4d affine = prostasim::testing::oblique_affine(2.0, 15.0, true);
    return meshing::mesh_label_image(prostasim::testing::synthetic_pelvis(2.0, &affine),
                            prostasim::testing::canonical_organs(), s, "synthetic", false)
        .mesh;
  }();
  return mesh;
}

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("prostasim_mesh_io_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

std::string run(const std::string& command) {
  std::string output;
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return output;
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  ::pclose(pipe);
  return output;
}

}  // namespace

TEST(MeshIo, MshRoundTripsThroughTheGmshApi) {
  const fs::path path = scratch("roundtrip.msh");
  meshing::write_mesh_msh(path, small_mesh());
  const meshing::TetMesh back = meshing::read_mesh_msh(path);
  const meshing::TetMesh& m = small_mesh();
  ASSERT_EQ(back.nodes.size(), m.nodes.size());
  EXPECT_EQ(back.tets, m.tets);
  EXPECT_EQ(back.tet_organ, m.tet_organ);
  double worst = 0;
  for (std::size_t n = 0; n < m.nodes.size(); ++n)
    worst = std::max(worst, (back.nodes[n] - m.nodes[n]).norm());
  EXPECT_LT(worst, 1e-9);
  EXPECT_EQ(back.organ_names.at(5), "pubic_bone");
  EXPECT_EQ(back.organ_names.at(4), "rectal_wall");
  // No temporary file left beside it.
  for (const auto& entry : fs::directory_iterator(path.parent_path()))
    EXPECT_EQ(entry.path().filename().string().find(".roundtrip"), std::string::npos);
}

TEST(MeshIo, GmshCheckReportsNoErrorAndNoNegativeVolume) {
  const fs::path path = scratch("check.msh");
  meshing::write_mesh_msh(path, small_mesh());
  const std::string out = run("gmsh " + path.string() + " -check");
  EXPECT_NE(out.find("Info"), std::string::npos) << out;  // gmsh actually ran
  EXPECT_EQ(out.find("rror"), std::string::npos) << out;
  EXPECT_EQ(out.find("negative volume"), std::string::npos) << out;
  EXPECT_NE(out.find(std::to_string(small_mesh().tet_count())), std::string::npos) << out;
}

TEST(MeshIo, GmshCheckCatchesAnInvertedTetrahedron) {
  // The negative control: the grep above must be able to fail.
  meshing::TetMesh bad = small_mesh();
  std::swap(bad.tets[0][1], bad.tets[0][2]);
  const fs::path path = scratch("inverted.msh");
  meshing::write_mesh_msh(path, bad);
  const std::string out = run("gmsh " + path.string() + " -check");
  EXPECT_NE(out.find("negative volume"), std::string::npos) << out;
}

TEST(MeshIo, MeshioReadsMshAndVtuWithOrganDataIntact) {
  const fs::path msh = scratch("meshio.msh"), vtu = scratch("meshio.vtu");
  meshing::write_mesh_msh(msh, small_mesh());
  meshing::write_mesh_vtu(vtu, small_mesh());
  const fs::path script = scratch("read.py");
  // meshio 5 refuses VTK string arrays (the VTU's SPACE field data): taught to read them as their
  // bytes, the one line a meshio user of our VTUs needs (docs/meshing.md).
  std::ofstream(script) << R"(import sys, meshio, meshio.vtu._vtu, numpy as np
meshio.vtu._vtu.vtu_to_numpy_type.setdefault('String', np.uint8)
for path, key in ((sys.argv[1], 'gmsh:physical'), (sys.argv[2], 'organ')):
    m = meshio.read(path)
    organ = m.cell_data_dict[key]['tetra']
    t = m.cells_dict['tetra']; p = m.points[t]
    vol = np.einsum('ij,ij->i', p[:,1]-p[:,0], np.cross(p[:,2]-p[:,0], p[:,3]-p[:,0])) / 6
    counts = ' '.join(f'{o}:{(organ == o).sum()}' for o in sorted(set(organ)))
    print(path.split('.')[-1], len(m.points), len(t), counts, int((vol <= 0).sum()))
m = meshio.read(sys.argv[1])
print('names', ' '.join(sorted(k for k in m.field_data)))
print('space', bytes(meshio.read(sys.argv[2]).field_data['SPACE']).rstrip(b'\0').decode())
)";
  const std::string out = run("/usr/bin/python3 " + script.string() + " " + msh.string() + " " + vtu.string());
  std::map<int, int> counts;
  for (int o : small_mesh().tet_organ) ++counts[o];
  std::ostringstream expected;
  expected << small_mesh().nodes.size() << ' ' << small_mesh().tet_count();
  for (const auto& [o, n] : counts) expected << ' ' << o << ':' << n;
  expected << " 0";
  EXPECT_NE(out.find("msh " + expected.str()), std::string::npos) << out << "\nexpected " << expected.str();
  EXPECT_NE(out.find("vtu " + expected.str()), std::string::npos) << out;
  EXPECT_NE(out.find("names adipose bladder prostate pubic_bone rectal_wall spine"), std::string::npos) << out;
  EXPECT_NE(out.find("space RAS"), std::string::npos) << out;
}

TEST(MeshIo, VtuSaysSpaceRasInItsFieldDataAsSlicerReadsIt) {
  // Python's XML parser, not our bytes: the dataset's FieldData holds a String array SPACE whose
  // characters (VTK's ascii string encoding: codes, NUL-terminated) spell RAS.
  const fs::path vtu = scratch("space.vtu");
  meshing::write_mesh_vtu(vtu, small_mesh());
  const fs::path script = scratch("space.py");
  std::ofstream(script) << R"(import sys, xml.etree.ElementTree as ET
grid = ET.parse(sys.argv[1]).getroot().find('UnstructuredGrid')
arrays = [a for a in grid.find('FieldData') if a.get('Name') == 'SPACE']
assert len(arrays) == 1 and arrays[0].get('type') == 'String', arrays
print('SPACE=' + bytes(int(c) for c in arrays[0].text.split()).split(b'\0')[0].decode())
)";
  const std::string out = run("/usr/bin/python3 " + script.string() + " " + vtu.string());
  EXPECT_NE(out.find("SPACE=RAS"), std::string::npos) << out;
}

TEST(MeshIo, MshSurfaceGroupsHoldTheirTrianglesForGmsh) {
  // Two named triangle groups on the small mesh, read back by gmsh's own Python API: dimension-2
  // physical groups with those names whose nodes are the triangles' nodes.
  const meshing::TetMesh& m = small_mesh();
  std::map<std::string, std::vector<std::array<int, 3>>> groups;
  groups["first"] = {{0, 1, 2}, {1, 2, 3}};
  groups["second"] = {{m.tets[5][0], m.tets[5][1], m.tets[5][2]}};
  const fs::path msh = scratch("groups.msh");
  meshing::write_mesh_msh(msh, m, groups);
  EXPECT_EQ(meshing::read_mesh_msh(msh).tets, m.tets);  // the volume reader ignores the surfaces
  const fs::path script = scratch("groups.py");
  std::ofstream(script) << R"(import sys, gmsh
gmsh.initialize(); gmsh.option.setNumber('General.Terminal', 0); gmsh.open(sys.argv[1])
for dim, tag in gmsh.model.getPhysicalGroups(2):
    nodes, _ = gmsh.model.mesh.getNodesForPhysicalGroup(dim, tag)
    types, elements, _ = gmsh.model.mesh.getElements(dim, gmsh.model.getEntitiesForPhysicalGroup(dim, tag)[0])
    print('group', gmsh.model.getPhysicalName(dim, tag), list(types), len(elements[0]),
          ' '.join(str(int(n) - 1) for n in sorted(nodes)))
gmsh.finalize()
)";
  const std::string out = run("/usr/bin/python3 " + script.string() + " " + msh.string());
  EXPECT_NE(out.find("group first [2] 2 0 1 2 3\n"), std::string::npos) << out;
  std::vector<int> second{m.tets[5][0], m.tets[5][1], m.tets[5][2]};
  std::sort(second.begin(), second.end());
  EXPECT_NE(out.find(fmt::format("group second [2] 1 {} {} {}\n", second[0], second[1], second[2])),
            std::string::npos) << out;
}

TEST(MeshIo, ReadingAMissingOrBrokenMshIsAnInputError) {
  EXPECT_THROW(meshing::read_mesh_msh(scratch("missing.msh")), pipeline::InputError);
  const fs::path broken = scratch("broken.msh");
  std::ofstream(broken) << "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 2\n";
  EXPECT_THROW(meshing::read_mesh_msh(broken), pipeline::InputError);
}

TEST(MeshIo, NodeSetsRoundTrip) {
  meshing::NodeSets sets;
  sets.sets["rigid:spine"] = {1, 5, 9};
  sets.sets["rectal_lumen"] = {};
  sets.sets["outer_boundary"] = {0, 2};
  const fs::path path = scratch("node_sets.json");
  meshing::write_node_sets(path, sets);
  EXPECT_EQ(meshing::read_node_sets(path).sets, sets.sets);
  std::ofstream(path) << R"({"sets": {"a": [1, -2]}})";
  EXPECT_THROW(meshing::read_node_sets(path), pipeline::InputError);
}
