#include "report_html.hpp"

#include <openssl/evp.h>

#include <algorithm>
#include <set>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "lock_file.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "runner.hpp"
#include "stage_graph.hpp"

namespace prostasim::driver {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string escape(const std::string& text) {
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

std::string base64(const std::string& bytes) {
  std::string out(4 * ((bytes.size() + 2) / 3) + 1, '\0');
  const int n = EVP_EncodeBlock(reinterpret_cast<unsigned char*>(out.data()),
                                reinterpret_cast<const unsigned char*>(bytes.data()),
                                static_cast<int>(bytes.size()));
  out.resize(static_cast<size_t>(n));
  return out;
}

std::string scalar_text(const json& value) {
  if (value.is_string()) return escape(value.get<std::string>());
  if (value.is_number_float()) {
    const double v = value.get<double>();
    return fmt::format("{:.6g}", v);
  }
  if (value.is_null()) return "";
  return escape(value.dump());
}

bool is_scalar(const json& value) { return !value.is_object() && !value.is_array(); }
bool all_scalar(const json& value) {
  return std::all_of(value.begin(), value.end(), [](const json& v) { return is_scalar(v); });
}

std::string render(const json& value, int depth);

// One table cell: scalars as they are, short arrays joined, small objects as "key: value; ...".
std::string compact(const json& value) {
  if (is_scalar(value)) return scalar_text(value);
  if (value.is_array() && all_scalar(value) && value.size() <= 8) {
    std::vector<std::string> items;
    for (const auto& v : value) items.push_back(scalar_text(v));
    return fmt::format("{}", fmt::join(items, ", "));
  }
  if (value.is_object() && value.size() <= 6) {
    std::vector<std::string> items;
    for (auto it = value.begin(); it != value.end(); ++it)
      items.push_back(escape(it.key()) + ": " + compact(*it));
    return fmt::format("{}", fmt::join(items, "; "));
  }
  return "<details><summary>" + std::to_string(value.size()) + " entries</summary>" +
         render(value, 2) + "</details>";
}

// Renders any JSON a stage wrote: key/value tables for flat objects, one row per entry for
// objects or arrays of flat objects (per organ, per marker), collapsible blocks for the rest.
std::string render(const json& value, int depth) {
  if (is_scalar(value)) return scalar_text(value);
  if (value.is_array() && all_scalar(value)) {
    std::vector<std::string> items;
    for (const auto& v : value) items.push_back(scalar_text(v));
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
    for (const auto& c : columns) out += "<th>" + escape(c) + "</th>";
    out += "</tr>\n";
    size_t shown = 0;
    for (auto it = value.begin(); it != value.end() && shown < 200; ++it, ++shown) {
      out += "<tr>";
      if (value.is_object()) out += "<th>" + escape(it.key()) + "</th>";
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
    for (const auto& v : value) out += "<li>" + render(v, depth + 1) + "</li>";
    return out + "</ol>";
  }
  out += "<table>";
  for (auto it = value.begin(); it != value.end(); ++it) {
    if (is_scalar(*it) || (it->is_array() && all_scalar(*it)))
      out += "<tr><th>" + escape(it.key()) + "</th><td>" + render(*it, depth + 1) + "</td></tr>\n";
    else
      out += "<tr><th>" + escape(it.key()) + "</th><td><details" + (depth < 1 ? " open" : "") +
             "><summary>" + escape(it.key()) + "</summary>" + render(*it, depth + 1) +
             "</details></td></tr>\n";
  }
  return out + "</table>\n";
}

// Files of the case worth showing, skipping logs and the driver's own state.
std::vector<fs::path> find_files(const fs::path& case_dir, const std::string& extension) {
  std::vector<fs::path> found;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(case_dir, ec); !ec && it != fs::end(it);
       it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (it->is_directory() && (name == "logs" || name[0] == '.' || it.depth() > 3)) {
      it.disable_recursion_pending();
      continue;
    }
    if (it->is_regular_file() && it->path().extension() == extension && name[0] != '.')
      found.push_back(it->path());
  }
  std::sort(found.begin(), found.end());
  return found;
}

struct Section {
  std::string title;
  std::vector<std::string> patterns;  // file names that belong here
};

const std::vector<Section> kSections = {
    {"Segmentation: volumes and Dice", {"segmentation.json"}},
    {"Surfaces", {"surfaces.json"}},
    {"Mesh quality", {"mesh_quality.json"}},
    {"Materials and model", {"model.json", "materials.json"}},
    {"Simulations", {"summary.json"}},
    {"Simulated versus measured", {"comparison.json"}},
    {"Diagnosis", {"diagnosis.json"}},
};

const char* kStyle = R"(<style>
body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
h1{font-size:1.6em} h2{border-bottom:2px solid #446;padding-bottom:.2em;margin-top:2em}
h3{font-size:1em;color:#446} table{border-collapse:collapse;margin:.4em 0;font-size:.9em}
table{display:block;overflow-x:auto;max-width:100%}
th,td{border:1px solid #ccc;padding:.2em .5em;text-align:left;vertical-align:top}
th{background:#eef} .stale{color:#a40} .ok{color:#070} .missing{color:#888;font-style:italic}
figure{display:inline-block;margin:.5em;max-width:100%} img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.8em;color:#555}
</style>)";

}  // namespace

fs::path write_report(const PipelineSpec& spec, const fs::path& output) {
  const fs::path target = output.empty() ? spec.case_dir / "report.html" : fs::absolute(output);
  LockFile lock(spec.case_dir / "prostasim.lock.json");
  std::string html = "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>ProstaSim case " +
                     escape(spec.case_dir.filename().string()) + "</title>" + kStyle + "</head><body>\n";
  html += "<h1>ProstaSim case " + escape(spec.case_dir.filename().string()) + "</h1>\n";
  html += "<p>Case folder <code>" + escape(spec.case_dir.string()) + "</code>.</p>\n";

  html += "<h2>Stages</h2>\n<table><tr><th>stage</th><th>last completed</th><th>time (s)</th>"
          "<th>log</th></tr>\n";
  for (const auto& name : plan_order(spec, {})) {
    const json* record = lock.find(name);
    html += "<tr><th>" + escape(name) + "</th>";
    if (record)
      html += "<td>" + scalar_text(record->value("completed_at", json(""))) + "</td><td>" +
              scalar_text(record->value("duration_s", json(""))) + "</td><td>" +
              scalar_text(record->value("log", json(""))) + "</td>";
    else
      html += "<td class=\"missing\" colspan=\"3\">not run</td>";
    html += "</tr>\n";
  }
  html += "</table>\n";

  const auto reports = find_files(spec.case_dir, ".json");
  for (const auto& section : kSections) {
    html += "<h2>" + escape(section.title) + "</h2>\n";
    bool any = false;
    for (const auto& path : reports) {
      if (std::find(section.patterns.begin(), section.patterns.end(), path.filename().string()) ==
          section.patterns.end())
        continue;
      any = true;
      html += "<h3>" + escape(fs::relative(path, spec.case_dir).string()) + "</h3>\n";
      try {
        html += render(read_json_file(path), 0);
      } catch (const std::exception& e) {
        html += "<p class=\"missing\">unreadable: " + escape(e.what()) + "</p>\n";
      }
    }
    if (!any) html += "<p class=\"missing\">no report yet (the stage has not run in this case)</p>\n";
  }

  html += "<h2>Figures</h2>\n";
  const auto figures = find_files(spec.case_dir, ".png");
  if (figures.empty()) html += "<p class=\"missing\">no figures yet</p>\n";
  for (const auto& path : figures) {
    const std::string caption = fs::relative(path, spec.case_dir).string();
    html += "<figure><img alt=\"" + escape(caption) + "\" src=\"data:image/png;base64," +
            base64(read_text_file(path)) + "\"><figcaption>" + escape(caption) +
            "</figcaption></figure>\n";
  }
  html += "</body></html>\n";
  write_text_atomic(target, html);
  return target;
}

}  // namespace prostasim::driver
