// read_mesh_msh (gmsh's MSH reader behind our checks) on arbitrary bytes named ".msh".
#include "fuzz_support.hpp"
#include "prostasim/meshing/mesh_io.hpp"
#include "prostasim/pipeline/errors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace prostasim;
  try {
    (void)meshing::read_mesh_msh(fuzz::write_input("mesh.msh", data, size));
  } catch (const pipeline::InputError&) {
  }
  return 0;
}
