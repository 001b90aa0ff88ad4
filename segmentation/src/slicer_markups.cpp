#include "prostasim/segmentation/slicer_markups.hpp"

#include <cmath>

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::segmentation {
namespace fs = std::filesystem;
using Json = nlohmann::json;

const char* const kMarkupsSchemaUrl =
    "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/"
    "Schema/markups-schema-v1.0.3.json#";

namespace {

struct TypeName {
  MarkupType type;
  const char* name;
};
constexpr TypeName kTypeNames[] = {
    {MarkupType::fiducial, "Fiducial"}, {MarkupType::line, "Line"},
    {MarkupType::angle, "Angle"},       {MarkupType::curve, "Curve"},
    {MarkupType::closed_curve, "ClosedCurve"}, {MarkupType::plane, "Plane"},
    {MarkupType::roi, "ROI"},
};

[[noreturn]] void refuse(const std::string& source, const std::string& problem) {
  throw pipeline::InputError(fmt::format("{}: {}", source, problem));
}

std::string markup_place(std::size_t index, const Json& markup) {
  const auto name = markup.find("name");
  if (name != markup.end() && name->is_string() && !name->get<std::string>().empty()) {
    return fmt::format("markup {} (\"{}\")", index, name->get<std::string>());
  }
  return fmt::format("markup {}", index);
}

std::string optional_string(const std::string& source, const std::string& where, const Json& object,
                            const char* key) {
  const auto it = object.find(key);
  if (it == object.end() || it->is_null()) return {};
  if (!it->is_string()) refuse(source, fmt::format("{}: \"{}\" must be a string", where, key));
  return it->get<std::string>();
}

Eigen::Vector3d vector_of(const std::string& source, const std::string& where, const Json& value) {
  if (!value.is_array() || value.size() != 3) {
    refuse(source, fmt::format("{}: \"position\" must be three numbers", where));
  }
  Eigen::Vector3d out;
  for (int a = 0; a < 3; ++a) {
    if (!value[a].is_number() || !std::isfinite(value[a].get<double>())) {
      refuse(source, fmt::format("{}: \"position\" must be three finite numbers", where));
    }
    out[a] = value[a].get<double>();
  }
  return out;
}

double millimetres_per_unit(const std::string& source, const std::string& where, const Json& markup) {
  const auto it = markup.find("coordinateUnits");
  if (it == markup.end() || it->is_null()) return 1.0;
  std::string unit;
  if (it->is_string()) unit = it->get<std::string>();
  if (it->is_array() && !it->empty() && (*it)[0].is_string()) unit = (*it)[0].get<std::string>();
  if (unit == "mm") return 1.0;
  if (unit == "um") return 0.001;
  refuse(source, fmt::format("{}: coordinateUnits {} is not \"mm\" or \"um\"", where, it->dump()));
}

Json display_json(const std::array<double, 3>& color) {
  return {{"visibility", true},
          {"opacity", 1.0},
          {"color", color},
          {"selectedColor", color},
          {"activeColor", {0.4, 1.0, 0.0}},
          {"propertiesLabelVisibility", false},
          {"pointLabelsVisibility", true},
          {"textScale", 3.0},
          {"glyphType", "Sphere3D"},
          {"glyphScale", 1.0},
          {"glyphSize", 5.0},
          {"useGlyphScale", true},
          {"sliceProjection", false},
          {"lineThickness", 0.2},
          {"lineColorFadingStart", 1.0},
          {"lineColorFadingEnd", 10.0},
          {"handlesInteractive", false}};
}

}  // namespace

std::string to_string(MarkupType type) {
  for (const TypeName& t : kTypeNames)
    if (t.type == type) return t.name;
  return "Fiducial";
}

Eigen::Vector3d lps_from_ras(const Eigen::Vector3d& ras) { return {-ras.x(), -ras.y(), ras.z()}; }

Json markups_json(const std::vector<Markup>& markups, MarkupsFrame frame) {
  const bool lps = frame == MarkupsFrame::lps;
  // The point orientation Slicer writes is the identity in RAS, expressed in the file's frame.
  const Json orientation = lps ? Json::array({-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0})
                               : Json::array({1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0});
  Json list = Json::array();
  for (const Markup& markup : markups) {
    Json points = Json::array();
    for (std::size_t p = 0; p < markup.points.size(); ++p) {
      const MarkupControlPoint& point = markup.points[p];
      PROSTASIM_CHECK(!point.defined || point.position_ras_mm.allFinite(), pipeline::InternalError,
                      fmt::format("markup \"{}\" point {} has a non-finite position", markup.name, p));
      const Eigen::Vector3d position = !point.defined ? Eigen::Vector3d::Zero()
                                       : lps ? lps_from_ras(point.position_ras_mm)
                                             : point.position_ras_mm;
      points.push_back({{"id", std::to_string(p + 1)},
                        {"label", point.label},
                        {"description", point.description},
                        {"associatedNodeID", ""},
                        {"position", {position.x(), position.y(), position.z()}},
                        {"orientation", orientation},
                        {"selected", true},
                        {"locked", markup.locked},
                        {"visibility", true},
                        {"positionStatus", point.defined ? "defined" : "undefined"}});
    }
    list.push_back({{"type", to_string(markup.type)},
                    {"name", markup.name},
                    {"coordinateSystem", lps ? "LPS" : "RAS"},
                    {"coordinateUnits", "mm"},
                    {"locked", markup.locked},
                    {"fixedNumberOfControlPoints", false},
                    {"labelFormat", "%N-%d"},
                    {"lastUsedControlPointNumber", markup.points.size()},
                    {"controlPoints", points},
                    {"measurements", Json::array()},
                    {"display", display_json(markup.color)}});
  }
  return {{"@schema", kMarkupsSchemaUrl}, {"markups", list}};
}

void write_slicer_markups(const fs::path& path, const std::vector<Markup>& markups, MarkupsFrame frame) {
  PROSTASIM_CHECK(!markups.empty(), pipeline::UsageError,
                  fmt::format("{}: a markups file needs at least one markup", path.string()));
  pipeline::write_json_atomic(path, markups_json(markups, frame));
}

std::vector<Markup> markups_from_json(const Json& document, const std::string& source) {
  if (!document.is_object()) refuse(source, "is not a JSON object (a Slicer markups file is one)");
  const auto schema = document.find("@schema");
  if (schema == document.end() || !schema->is_string()) {
    refuse(source, "has no \"@schema\": not a 3D Slicer markups file (.mrk.json)");
  }
  if (schema->get<std::string>().find("markups-schema-v1.") == std::string::npos) {
    refuse(source, fmt::format("\"@schema\" is \"{}\", not a 3D Slicer markups schema 1.x",
                               schema->get<std::string>()));
  }
  const auto list = document.find("markups");
  if (list == document.end() || !list->is_array()) refuse(source, "has no \"markups\" array");
  std::vector<Markup> out;
  for (std::size_t m = 0; m < list->size(); ++m) {
    const Json& item = (*list)[m];
    if (!item.is_object()) refuse(source, fmt::format("markup {} is not an object", m));
    const std::string where = markup_place(m, item);
    Markup markup;
    markup.name = optional_string(source, where, item, "name");
    const std::string type = optional_string(source, where, item, "type");
    if (type.empty()) refuse(source, fmt::format("{}: no \"type\"", where));
    bool known = false;
    for (const TypeName& t : kTypeNames) {
      if (type == t.name) {
        markup.type = t.type;
        known = true;
      }
    }
    if (!known) {
      refuse(source, fmt::format("{}: type \"{}\" is not one of Fiducial, Line, Angle, Curve, "
                                 "ClosedCurve, Plane, ROI",
                                 where, type));
    }
    std::string frame = optional_string(source, where, item, "coordinateSystem");
    if (frame.empty()) frame = "LPS";  // the schema's default
    if (frame != "LPS" && frame != "RAS") {
      refuse(source, fmt::format("{}: coordinateSystem \"{}\" is not \"LPS\" or \"RAS\"", where, frame));
    }
    const double scale = millimetres_per_unit(source, where, item);
    if (const auto locked = item.find("locked"); locked != item.end() && locked->is_boolean()) {
      markup.locked = locked->get<bool>();
    }
    if (const auto display = item.find("display"); display != item.end() && display->is_object()) {
      const auto color = display->find("color");
      if (color != display->end() && color->is_array() && color->size() == 3 &&
          (*color)[0].is_number() && (*color)[1].is_number() && (*color)[2].is_number()) {
        for (int c = 0; c < 3; ++c) markup.color[c] = (*color)[c].get<double>();
      }
    }
    const auto points = item.find("controlPoints");
    if (points != item.end() && !points->is_null()) {
      if (!points->is_array()) refuse(source, fmt::format("{}: \"controlPoints\" is not an array", where));
      for (std::size_t p = 0; p < points->size(); ++p) {
        const Json& entry = (*points)[p];
        const std::string point_where = fmt::format("{} control point {}", where, p);
        if (!entry.is_object()) refuse(source, fmt::format("{} is not an object", point_where));
        MarkupControlPoint point;
        point.label = optional_string(source, point_where, entry, "label");
        point.description = optional_string(source, point_where, entry, "description");
        const std::string status = optional_string(source, point_where, entry, "positionStatus");
        if (!status.empty() && status != "defined" && status != "preview" && status != "undefined") {
          refuse(source, fmt::format("{}: positionStatus \"{}\" is not defined, preview or undefined",
                                     point_where, status));
        }
        point.defined = status != "undefined";
        if (point.defined) {
          const auto position = entry.find("position");
          if (position == entry.end()) refuse(source, fmt::format("{}: no \"position\"", point_where));
          Eigen::Vector3d p3 = vector_of(source, point_where, *position) * scale;
          point.position_ras_mm = frame == "LPS" ? lps_from_ras(p3) : p3;
        }
        markup.points.push_back(std::move(point));
      }
    }
    out.push_back(std::move(markup));
  }
  return out;
}

std::vector<Markup> read_slicer_markups(const fs::path& path) {
  const std::string text = pipeline::read_text_file(path);
  Json document;
  try {
    document = Json::parse(text);
  } catch (const Json::parse_error& e) {
    refuse(path.string(), fmt::format("not valid JSON ({})", e.what()));
  }
  return markups_from_json(document, path.string());
}

Markup point_list(const std::string& name, const std::vector<std::string>& labels,
                  const std::vector<Eigen::Vector3d>& positions_ras_mm) {
  PROSTASIM_CHECK(labels.size() == positions_ras_mm.size(), pipeline::InternalError,
                  fmt::format("point list \"{}\": {} labels for {} points", name, labels.size(),
                              positions_ras_mm.size()));
  Markup markup;
  markup.type = MarkupType::fiducial;
  markup.name = name;
  for (std::size_t p = 0; p < labels.size(); ++p) markup.points.push_back({labels[p], "", positions_ras_mm[p], true});
  return markup;
}

Markup open_curve(const std::string& name, const std::vector<Eigen::Vector3d>& positions_ras_mm) {
  Markup markup;
  markup.type = MarkupType::curve;
  markup.name = name;
  markup.color = {1.0, 1.0, 0.0};
  for (std::size_t p = 0; p < positions_ras_mm.size(); ++p) {
    markup.points.push_back({fmt::format("{}-{}", name, p + 1), "", positions_ras_mm[p], true});
  }
  return markup;
}

Markup line_segment(const std::string& name, const Eigen::Vector3d& start_ras_mm,
                    const Eigen::Vector3d& end_ras_mm) {
  Markup markup;
  markup.type = MarkupType::line;
  markup.name = name;
  markup.color = {0.4, 1.0, 1.0};
  markup.points.push_back({"entry", "", start_ras_mm, true});
  markup.points.push_back({"direction", "", end_ras_mm, true});
  return markup;
}

EntryAndDirection read_entry_and_direction(const fs::path& path) {
  const std::vector<Markup> markups = read_slicer_markups(path);
  auto defined_points = [](const Markup& markup) {
    std::vector<Eigen::Vector3d> points;
    for (const MarkupControlPoint& p : markup.points)
      if (p.defined) points.push_back(p.position_ras_mm);
    return points;
  };
  const Markup* chosen = nullptr;
  for (const Markup& m : markups)
    if (!chosen && m.type == MarkupType::line) chosen = &m;
  for (const Markup& m : markups)
    if (!chosen && m.type == MarkupType::fiducial && defined_points(m).size() == 2) chosen = &m;
  if (!chosen) {
    refuse(path.string(), "has no Line markup and no point list of exactly two points: place a "
                          "Line in Slicer from the entry point along the insertion direction");
  }
  const std::vector<Eigen::Vector3d> points = defined_points(*chosen);
  if (points.size() != 2) {
    refuse(path.string(), fmt::format("line \"{}\" has {} defined points, not 2", chosen->name,
                                      points.size()));
  }
  const Eigen::Vector3d along = points[1] - points[0];
  if (!(along.norm() > 1e-3)) {
    refuse(path.string(), fmt::format("the two points of \"{}\" coincide: no direction", chosen->name));
  }
  EntryAndDirection result;
  result.entry_ras_mm = points[0];
  result.direction = along.normalized();
  result.source = fmt::format("{}: {}", path.string(), chosen->name.empty() ? to_string(chosen->type) : chosen->name);
  return result;
}

}  // namespace prostasim::segmentation
