#pragma once
// A displacement time series for ParaView: one VTU per output time (points in the reference
// configuration, point data displacement_mm, cell data organ; base64 binary arrays, which
// ParaView and meshio read) and a .pvd collection that indexes them by time.
// Each file is written atomically; the .pvd is rewritten after each VTU, so it only ever lists
// complete files.
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "prostasim/meshing/tet_mesh.hpp"

namespace prostasim::fem {

// One VTU file (atomic). displacement: 3 per node (mm).
void write_displacement_vtu(const std::filesystem::path& path, const meshing::TetMesh& mesh,
                            const Eigen::VectorXd& displacement_mm);

class VtuSeries {
 public:
  // Files go to <folder>/<stem>_NNNNN.vtu (a subfolder "<stem>/" of folder), index <folder>/<stem>.pvd.
  VtuSeries(std::filesystem::path folder, std::string stem, const meshing::TetMesh& mesh);
  void add(double time_s, const Eigen::VectorXd& displacement_mm);
  int size() const { return static_cast<int>(entries_.size()); }
  const std::filesystem::path& pvd_path() const { return pvd_; }
  double seconds_writing() const { return seconds_; }

 private:
  std::filesystem::path folder_;
  std::string stem_;
  const meshing::TetMesh* mesh_;
  std::filesystem::path pvd_;
  std::vector<std::pair<double, std::string>> entries_;  // time, path relative to folder
  std::pair<std::string, std::string> mesh_parts_;       // a VTU before and after its point data
  double seconds_ = 0.0;
};

}  // namespace prostasim::fem
