#pragma once
// The surface stage's verdict per organ: the Polygon_mesh_processing checks of its surface, the
// reasons it fails (if any), and the report lines and JSON the stage prints and writes.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "prostasim/meshing/mesh_quality.hpp"
#include "prostasim/meshing/organ_surfaces.hpp"

namespace prostasim::meshing {

struct OrganSurfaceVerdict {
  const OrganSurface* surface = nullptr;
  SurfaceCheck check;
  double voxel_volume_mm3 = 0;
  double volume_error = 0;  // relative: (enclosed - voxel) / voxel
  LengthStats edges_mm;
  double facet_size_mm = 0;
  double facet_distance_mm = 0;
  std::vector<std::string> reasons;  // empty: written
  bool ok() const { return reasons.empty(); }
  std::string reason_text() const;  // the reasons, comma-separated
};

// Checks every organ's surface. It fails when it has no triangles, is not closed, has crossing
// triangles, is not outward oriented, or (organs of 10 cm^3 and more) encloses a volume off its
// voxels' by more than volume_tolerance; the reason names the setting to change.
std::vector<OrganSurfaceVerdict> judge_organ_surfaces(const SurfaceMeshResult& result,
                                                      const MeshQuality& quality,
                                                      double volume_tolerance);

// A fixed-width table, one line per organ, with "written" or "FAILED".
std::string organ_surface_table(const std::vector<OrganSurfaceVerdict>& verdicts);
nlohmann::json to_json(const OrganSurfaceVerdict& verdict);
// Every meshing try: each organ's facet size and mean edge, the organs sound, the time.
nlohmann::json surface_tries_json(const SurfaceMeshResult& result);

}  // namespace prostasim::meshing
