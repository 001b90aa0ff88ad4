#pragma once
// A 3D Slicer scene (.mrml) that loads a case's results at the right place: the cleaned label
// map (with an organ colour table), organ surface models, the deformed mesh series and the
// markups files. Slicer reads the files themselves; the scene says which, how to show them and
// in which frame (models: coordinateSystem="RAS", as every ProstaSim file is).
//
// Paths are stored relative to the scene's folder, URL-encoded as Slicer writes them. A mesh
// series becomes one model per frame named "<series> <frame>", the last frame shown, the others
// hidden (Slicer's Sequences need a bundled .seq.mrb, which a plain scene cannot reference).
#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "prostasim/segmentation/organ_table.hpp"
#include "prostasim/segmentation/slicer_markups.hpp"

namespace prostasim::segmentation {

using Rgb = std::array<double, 3>;  // each in [0, 1]

struct SceneLabelColor {
  int value = 0;
  std::string name;
  Rgb color{0.5, 0.5, 0.5};
};

struct SceneLabelMap {
  std::string name = "labels";
  std::filesystem::path file;             // NIfTI or NRRD label map
  std::vector<SceneLabelColor> colors;    // written as a colour table beside the scene
};

struct SceneModel {
  std::string name;
  std::filesystem::path file;  // .vtk, .vtp, .vtu, .stl, .ply, .obj
  Rgb color{0.8, 0.8, 0.8};
  double opacity = 1.0;
  bool visible = true;
};

struct SceneMeshFrame {
  std::string label;           // "t = 0.50 s" or the file stem
  std::filesystem::path file;  // .vtu
};

struct SceneMeshSeries {
  std::string name;
  std::vector<SceneMeshFrame> frames;  // in time order
  Rgb color{0.9, 0.7, 0.5};
};

struct SceneMarkups {
  std::string name;
  std::filesystem::path file;  // .mrk.json
  MarkupType type = MarkupType::fiducial;
};

struct SlicerScene {
  std::optional<SceneLabelMap> label_map;
  std::vector<SceneModel> models;
  std::vector<SceneMeshSeries> mesh_series;
  std::vector<SceneMarkups> markups;
};

// A colour per canonical organ (prostate, bladder, rectal wall, bones, adipose), grey otherwise.
Rgb organ_color(const std::string& organ);

// The scene as text; file paths relative to scene_folder. InputError naming the file when a
// referenced file does not exist (a scene that points at nothing would load empty).
std::string slicer_scene_xml(const SlicerScene& scene, const std::filesystem::path& scene_folder,
                             const std::string& color_table_file_name);

// Writes scene_path (.mrml) and, when there is a label map, its colour table
// "<scene stem>_labels.ctbl" beside it (Slicer's colour-table text: value name R G B A, 0-255).
// Both atomic; the same scene gives the same bytes.
void write_slicer_scene(const std::filesystem::path& scene_path, const SlicerScene& scene);

// What a case folder holds, gathered under its standard layout (only what exists):
// segment/labels_clean.nii.gz, surfaces/<organ>.stl|.ply (organs of segment/organs.csv, else
// of `organs`), results/<experiment>/fields/*.vtu (at most max_frames per series, evenly spaced,
// the last always kept) and every results/**/*.mrk.json.
SlicerScene case_scene(const std::filesystem::path& case_dir, const OrganTable& organs,
                       std::size_t max_frames = 25);

}  // namespace prostasim::segmentation
