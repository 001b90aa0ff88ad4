#include "prostasim/segmentation/slicer_scene.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::segmentation {
namespace fs = std::filesystem;

namespace {

std::string xml_escaped(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out += c;
    }
  }
  return out;
}

// Slicer URL-encodes file names in scenes (vtkMRMLNode::URLEncodeString) and decodes on reading.
std::string url_encoded(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '%': out += "%25"; break;
      case ' ': out += "%20"; break;
      case '\'': out += "%27"; break;
      case '>': out += "%3E"; break;
      case '<': out += "%3C"; break;
      case '"': out += "%22"; break;
      default: out += c;
    }
  }
  return out;
}

std::string rgb_text(const Rgb& c) {
  return fmt::format("{:.6g} {:.6g} {:.6g}", std::clamp(c[0], 0.0, 1.0), std::clamp(c[1], 0.0, 1.0),
                     std::clamp(c[2], 0.0, 1.0));
}

const char* markups_tag(MarkupType type) {
  switch (type) {
    case MarkupType::fiducial: return "MarkupsFiducial";
    case MarkupType::line: return "MarkupsLine";
    case MarkupType::angle: return "MarkupsAngle";
    case MarkupType::curve: return "MarkupsCurve";
    case MarkupType::closed_curve: return "MarkupsClosedCurve";
    case MarkupType::plane: return "MarkupsPlane";
    case MarkupType::roi: return "MarkupsROI";
  }
  return "MarkupsFiducial";
}

const char* markups_class(MarkupType type) {
  switch (type) {
    case MarkupType::fiducial: return "vtkMRMLMarkupsFiducialNode";
    case MarkupType::line: return "vtkMRMLMarkupsLineNode";
    case MarkupType::angle: return "vtkMRMLMarkupsAngleNode";
    case MarkupType::curve: return "vtkMRMLMarkupsCurveNode";
    case MarkupType::closed_curve: return "vtkMRMLMarkupsClosedCurveNode";
    case MarkupType::plane: return "vtkMRMLMarkupsPlaneNode";
    case MarkupType::roi: return "vtkMRMLMarkupsROINode";
  }
  return "vtkMRMLMarkupsFiducialNode";
}

class SceneXml {
 public:
  explicit SceneXml(fs::path folder) : folder_(std::move(folder)) {}

  // The next id of a MRML class: vtkMRMLModelNode1, vtkMRMLModelNode2, ...
  std::string id(const std::string& mrml_class) { return mrml_class + std::to_string(++count_[mrml_class]); }

  // A referenced file as the scene stores it, after checking it exists.
  std::string file_attribute(const fs::path& file, const std::string& what) {
    const fs::path absolute = file.is_absolute() ? file : folder_ / file;
    std::error_code ec;
    PROSTASIM_CHECK(fs::is_regular_file(absolute, ec), pipeline::InputError,
                    fmt::format("{}: not found ({} of the Slicer scene in {})", absolute.string(), what,
                                folder_.string()));
    const fs::path relative = fs::weakly_canonical(absolute).lexically_relative(fs::weakly_canonical(folder_));
    return xml_escaped(url_encoded((relative.empty() ? absolute : relative).generic_string()));
  }

  void element(const std::string& tag, const std::vector<std::pair<std::string, std::string>>& attributes) {
    text_ += " <" + tag;
    for (const auto& [name, value] : attributes) text_ += fmt::format("\n  {}=\"{}\"", name, value);
    text_ += "></" + tag + ">\n";
  }

  std::string text() const { return text_; }

 private:
  fs::path folder_;
  std::map<std::string, int> count_;
  std::string text_;
};

void add_model(SceneXml& xml, const std::string& name, const fs::path& file, const Rgb& color,
               double opacity, bool visible, const std::string& what) {
  const std::string model = xml.id("vtkMRMLModelNode");
  const std::string display = xml.id("vtkMRMLModelDisplayNode");
  const std::string storage = xml.id("vtkMRMLModelStorageNode");
  const std::string file_name = xml.file_attribute(file, what);
  xml.element("Model", {{"id", model}, {"name", xml_escaped(name)}, {"displayNodeRef", display},
                        {"storageNodeRef", storage}});
  xml.element("ModelDisplay", {{"id", display},
                               {"name", xml_escaped(name) + " display"},
                               {"color", rgb_text(color)},
                               {"opacity", fmt::format("{:.6g}", std::clamp(opacity, 0.0, 1.0))},
                               {"visibility", visible ? "true" : "false"},
                               {"visibility2D", visible ? "true" : "false"},
                               {"sliceIntersectionVisibility", visible ? "true" : "false"},
                               {"scalarVisibility", "false"},
                               {"backfaceCulling", "false"}});
  xml.element("ModelStorage", {{"id", storage}, {"name", xml_escaped(name) + " storage"},
                               {"fileName", file_name}, {"coordinateSystem", "RAS"}});
}

std::string color_table_text(const SceneLabelMap& label_map) {
  // Slicer colour-table text: one "value name R G B A" line per label, 0-255 components.
  std::string text = "# ProstaSim organ colours for " + label_map.name + "\n";
  std::vector<SceneLabelColor> colors = label_map.colors;
  std::sort(colors.begin(), colors.end(), [](const auto& a, const auto& b) { return a.value < b.value; });
  if (colors.empty() || colors.front().value != 0) text += "0 background 0 0 0 0\n";
  for (const SceneLabelColor& c : colors) {
    std::string name = c.name;
    std::replace(name.begin(), name.end(), ' ', '_');  // one token per name
    const auto byte = [](double v) { return static_cast<int>(std::lround(std::clamp(v, 0.0, 1.0) * 255)); };
    text += fmt::format("{} {} {} {} {} {}\n", c.value, name.empty() ? "label" : name, byte(c.color[0]),
                        byte(c.color[1]), byte(c.color[2]), c.value == 0 ? 0 : 255);
  }
  return text;
}

}  // namespace

Rgb organ_color(const std::string& organ) {
  // Close to Slicer's GenericAnatomyColors for these tissues, so users see familiar colours.
  static const std::map<std::string, Rgb> colors = {
      {"prostate", {0.87, 0.51, 0.40}},   {"bladder", {0.85, 0.73, 0.36}},
      {"rectal_wall", {0.69, 0.48, 0.40}}, {"pubic_bone", {0.95, 0.84, 0.57}},
      {"spine", {0.95, 0.84, 0.57}},       {"adipose", {0.90, 0.86, 0.55}},
  };
  const auto it = colors.find(organ);
  return it == colors.end() ? Rgb{0.7, 0.7, 0.7} : it->second;
}

std::string slicer_scene_xml(const SlicerScene& scene, const fs::path& scene_folder,
                             const std::string& color_table_file_name) {
  SceneXml xml(scene_folder);
  if (scene.label_map) {
    const SceneLabelMap& map = *scene.label_map;
    const std::string colors = xml.id("vtkMRMLColorTableNode");
    const std::string colors_storage = xml.id("vtkMRMLColorTableStorageNode");
    const std::string volume = xml.id("vtkMRMLLabelMapVolumeNode");
    const std::string display = xml.id("vtkMRMLLabelMapVolumeDisplayNode");
    const std::string storage = xml.id("vtkMRMLVolumeArchetypeStorageNode");
    const std::string volume_file = xml.file_attribute(map.file, "label map");
    xml.element("ColorTable", {{"id", colors}, {"name", xml_escaped(map.name) + " colours"},
                               {"storageNodeRef", colors_storage}});
    xml.element("ColorTableStorage", {{"id", colors_storage}, {"name", xml_escaped(map.name) + " colours storage"},
                                      {"fileName", xml_escaped(url_encoded(color_table_file_name))}});
    xml.element("LabelMapVolume", {{"id", volume}, {"name", xml_escaped(map.name)},
                                   {"displayNodeRef", display}, {"storageNodeRef", storage}});
    xml.element("LabelMapVolumeDisplay", {{"id", display}, {"name", xml_escaped(map.name) + " display"},
                                          {"colorNodeID", colors}, {"visibility", "true"},
                                          {"opacity", "1"}});
    xml.element("VolumeArchetypeStorage", {{"id", storage}, {"name", xml_escaped(map.name) + " storage"},
                                           {"fileName", volume_file}, {"useCompression", "1"}});
  }
  for (const SceneModel& model : scene.models) {
    add_model(xml, model.name, model.file, model.color, model.opacity, model.visible, "model " + model.name);
  }
  for (const SceneMeshSeries& series : scene.mesh_series) {
    for (std::size_t f = 0; f < series.frames.size(); ++f) {
      const SceneMeshFrame& frame = series.frames[f];
      add_model(xml, series.name + " " + frame.label, frame.file, series.color, 1.0,
                f + 1 == series.frames.size(), "frame of " + series.name);
    }
  }
  for (const SceneMarkups& markups : scene.markups) {
    const std::string node = xml.id(markups_class(markups.type));
    const std::string display = xml.id("vtkMRMLMarkupsDisplayNode");
    const std::string storage = xml.id("vtkMRMLMarkupsJsonStorageNode");
    const std::string file_name = xml.file_attribute(markups.file, "markups " + markups.name);
    xml.element(markups_tag(markups.type), {{"id", node}, {"name", xml_escaped(markups.name)},
                                            {"displayNodeRef", display}, {"storageNodeRef", storage},
                                            {"locked", "true"}});
    xml.element("MarkupsDisplay", {{"id", display}, {"name", xml_escaped(markups.name) + " display"},
                                   {"visibility", "true"}});
    xml.element("MarkupsJsonStorage", {{"id", storage}, {"name", xml_escaped(markups.name) + " storage"},
                                       {"fileName", file_name}, {"coordinateSystem", "LPS"}});
  }
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<MRML version=\"Slicer4.4.0\" userTags=\"\">\n" +
         xml.text() + "</MRML>\n";
}

void write_slicer_scene(const fs::path& scene_path, const SlicerScene& scene) {
  const fs::path folder = scene_path.has_parent_path() ? scene_path.parent_path() : fs::path(".");
  const std::string color_table = scene_path.stem().string() + "_labels.ctbl";
  const std::string xml = slicer_scene_xml(scene, folder, color_table);
  if (scene.label_map) pipeline::write_text_atomic(folder / color_table, color_table_text(*scene.label_map));
  pipeline::write_text_atomic(scene_path, xml);
}

SlicerScene case_scene(const fs::path& case_dir, const OrganTable& organs, std::size_t max_frames) {
  SlicerScene scene;
  std::error_code ec;
  const fs::path labels = case_dir / "segment/labels_clean.nii.gz";
  OrganTable present = organs;
  if (fs::exists(case_dir / "segment/organs.csv", ec)) present = OrganTable::read_csv(case_dir / "segment/organs.csv");
  if (fs::is_regular_file(labels, ec)) {
    SceneLabelMap map;
    map.name = "labels_clean";
    map.file = labels;
    for (const Organ& organ : present.organs()) map.colors.push_back({organ.id, organ.name, organ_color(organ.name)});
    scene.label_map = map;
  }
  for (const Organ& organ : present.organs()) {
    for (const char* extension : {".stl", ".ply"}) {
      const fs::path surface = case_dir / "surfaces" / (organ.name + extension);
      if (!fs::is_regular_file(surface, ec)) continue;
      // Surrounding tissue would hide everything inside it: shown faint.
      scene.models.push_back({organ.name, surface, organ_color(organ.name), organ.name == "adipose" ? 0.15 : 1.0, true});
      break;
    }
  }
  if (fs::is_regular_file(case_dir / "mesh/mesh.vtu", ec)) {
    scene.models.push_back({"volume mesh", case_dir / "mesh/mesh.vtu", {0.8, 0.8, 0.8}, 0.3, false});
  }
  const fs::path results = case_dir / "results";
  if (fs::is_directory(results, ec)) {
    std::vector<fs::path> experiments;
    for (const auto& entry : fs::directory_iterator(results, ec))
      if (entry.is_directory()) experiments.push_back(entry.path());
    std::sort(experiments.begin(), experiments.end());
    for (const fs::path& experiment : experiments) {
      std::vector<fs::path> frames;
      if (fs::is_directory(experiment / "fields", ec)) {
        for (const auto& entry : fs::directory_iterator(experiment / "fields", ec))
          if (entry.is_regular_file() && entry.path().extension() == ".vtu") frames.push_back(entry.path());
      }
      std::sort(frames.begin(), frames.end());
      if (!frames.empty()) {
        SceneMeshSeries series;
        series.name = experiment.filename().string();
        const std::size_t keep = std::min(std::max<std::size_t>(max_frames, 1), frames.size());
        for (std::size_t k = 0; k < keep; ++k) {
          // Evenly spaced, first and last included.
          const std::size_t index = keep == 1 ? frames.size() - 1 : k * (frames.size() - 1) / (keep - 1);
          series.frames.push_back({frames[index].stem().string(), frames[index]});
        }
        scene.mesh_series.push_back(std::move(series));
      }
    }
    std::vector<fs::path> markups_files;
    for (const auto& entry : fs::recursive_directory_iterator(results, ec)) {
      const std::string name = entry.path().filename().string();
      if (entry.is_regular_file() && name.size() > 9 && name.compare(name.size() - 9, 9, ".mrk.json") == 0) {
        markups_files.push_back(entry.path());
      }
    }
    std::sort(markups_files.begin(), markups_files.end());
    for (const fs::path& file : markups_files) {
      const std::vector<Markup> markups = read_slicer_markups(file);
      const fs::path relative = file.lexically_relative(results);
      std::string name = relative.generic_string();
      name = name.substr(0, name.size() - 9);
      std::replace(name.begin(), name.end(), '/', ' ');
      scene.markups.push_back({name, file, markups.empty() ? MarkupType::fiducial : markups.front().type});
    }
  }
  return scene;
}

}  // namespace prostasim::segmentation
