#include "report_json_view.hpp"

#include <algorithm>
#include <set>
#include <vector>

#include <fmt/format.h>

namespace prostasim::driver {
using nlohmann::json;

namespace {
bool is_scalar(const json& value) { return !value.is_object() && !value.is_array(); }
bool all_scalar(const json& value) {
  return std::all_of(value.begin(), value.end(), [](const json& v) { return is_scalar(v); });
}
}  // namespace

std::string html_escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '&': out += "&amp;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string scalar_html(const json& value) {
  if (value.is_string()) return html_escape(value.get<std::string>());
  if (value.is_number_float()) {
    const double v = value.get<double>();
    return fmt::format("{:.6g}", v);
  }
  if (value.is_null()) return "";
  return html_escape(value.dump());
}


// One table cell: scalars as they are, short arrays joined, small objects as "key: value; ...".
static std::string compact(const json& value) {
  if (is_scalar(value)) return scalar_html(value);
  if (value.is_array() && all_scalar(value) && value.size() <= 8) {
    std::vector<std::string> items;
    for (const auto& v : value) items.push_back(scalar_html(v));
    return fmt::format("{}", fmt::join(items, ", "));
  }
  if (value.is_object() && value.size() <= 6) {
    std::vector<std::string> items;
    for (auto it = value.begin(); it != value.end(); ++it)
      items.push_back(html_escape(it.key()) + ": " + compact(*it));
    return fmt::format("{}", fmt::join(items, "; "));
  }
  return "<details><summary>" + std::to_string(value.size()) + " entries</summary>" +
         json_html(value, 2) + "</details>";
}

// Renders any JSON a stage wrote: key/value tables for flat objects, one row per entry for
// objects or arrays of flat objects (per organ, per marker), collapsible blocks for the rest.
std::string json_html(const json& value, int depth) {
  if (is_scalar(value)) return scalar_html(value);
  if (value.is_array() && all_scalar(value)) {
    std::vector<std::string> items;
    for (const auto& v : value) items.push_back(scalar_html(v));
    if (items.size() > 24) {
      items.resize(24);
      items.push_back(fmt::format("... ({} values)", value.size()));
    }
    return fmt::format("{}", fmt::join(items, ", "));
  }
  // A collection of objects (per organ, per marker) reads best as one row per entry: columns
  // are the keys; a nested value in a cell is written compactly (an object of short arrays, such
  // as a bounding box, as "max: 18.5, 19.5, 5.5; min: ...").
  const bool rows_are_objects =
      value.size() >= 2 &&
      std::all_of(value.begin(), value.end(), [](const json& v) { return v.is_object(); });
  std::string out;
  if (rows_are_objects) {
    std::vector<std::string> columns;
    std::set<std::string> seen;
    for (const auto& row : value)
      for (auto it = row.begin(); it != row.end(); ++it)
        if (seen.insert(it.key()).second) columns.push_back(it.key());
    out += "<table><tr>";
    if (value.is_object()) out += "<th></th>";
    for (const auto& c : columns) out += "<th>" + html_escape(c) + "</th>";
    out += "</tr>\n";
    size_t shown = 0;
    for (auto it = value.begin(); it != value.end() && shown < 200; ++it, ++shown) {
      out += "<tr>";
      if (value.is_object()) out += "<th>" + html_escape(it.key()) + "</th>";
      for (const auto& c : columns)
        out += "<td>" + (it->contains(c) ? compact(it->at(c)) : std::string()) + "</td>";
      out += "</tr>\n";
    }
    out += "</table>\n";
    if (value.size() > shown) out += fmt::format("<p>({} rows, first {} shown)</p>", value.size(), shown);
    return out;
  }
  if (value.is_array()) {
    out += "<ol>";
    for (const auto& v : value) out += "<li>" + json_html(v, depth + 1) + "</li>";
    return out + "</ol>";
  }
  out += "<table>";
  for (auto it = value.begin(); it != value.end(); ++it) {
    if (is_scalar(*it) || (it->is_array() && all_scalar(*it)))
      out += "<tr><th>" + html_escape(it.key()) + "</th><td>" + json_html(*it, depth + 1) + "</td></tr>\n";
    else
      out += "<tr><th>" + html_escape(it.key()) + "</th><td><details" + (depth < 1 ? " open" : "") +
             "><summary>" + html_escape(it.key()) + "</summary>" + json_html(*it, depth + 1) +
             "</details></td></tr>\n";
  }
  return out + "</table>\n";
}

}  // namespace prostasim::driver
