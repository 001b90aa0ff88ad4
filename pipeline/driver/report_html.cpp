#include "report_html.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "report_case.hpp"
#include "report_json_view.hpp"
#include "report_sections.hpp"
#include "report_sources.hpp"
#include "report_stages.hpp"
#include "report_summary.hpp"

namespace prostasim::driver {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr const char* kAssetsFolder = "report_files";

fs::path three_dir() {
  if (const char* env = std::getenv("PROSTASIM_THREE_DIR")) return env;
  return "/usr/share/javascript/three";
}

// Copies a file into the assets folder being built (fsynced by write_text_atomic).
void copy_asset(const fs::path& from, const fs::path& to, const std::string& remedy) {
  if (!fs::is_regular_file(from))
    throw pipeline::InputError(fmt::format("{}: missing, the report's 3D view needs it ({})", from.string(), remedy));
  pipeline::write_text_atomic(to, pipeline::read_text_file(from));
}

// Builds report_files/ in a hidden folder beside it, then swaps it into place, so a reader
// never sees half of the old assets and half of the new.
json write_assets(const PipelineSpec& spec, const ReportCase& rc, const fs::path& assets) {
  const fs::path building = assets.parent_path() / fmt::format(".{}.tmp.{}", kAssetsFolder, ::getpid());
  fs::remove_all(building);
  fs::create_directories(building);
  try {
    const std::string three_remedy = "apt-get install libjs-three, or set PROSTASIM_THREE_DIR";
    copy_asset(three_dir() / "three.min.js", building / "three.min.js", three_remedy);
    copy_asset(three_dir() / "examples/js/controls/OrbitControls.js", building / "OrbitControls.js", three_remedy);
    copy_asset(fs::path(pipeline::scripts_dir()) / "report/view3d.js", building / "view3d.js", "part of ProstaSim's scripts/");
    const fs::path plan = building / ".plan.json";
    pipeline::write_json_atomic(plan, assets_plan(rc, spec));
    pipeline::run_python_script("report/report_assets.py", {plan.string(), building.string()});
    fs::remove(plan);
    json manifest = pipeline::read_json_file(building / "assets.json");
    const fs::path old = assets.parent_path() / fmt::format(".{}.old.{}", kAssetsFolder, ::getpid());
    fs::remove_all(old);
    if (fs::exists(assets)) fs::rename(assets, old);
    fs::rename(building, assets);
    fs::remove_all(old);
    return manifest;
  } catch (...) {
    std::error_code ec;
    fs::remove_all(building, ec);
    throw;
  }
}

const char* kStyle = R"(<style>
*{box-sizing:border-box}
body{font-family:system-ui,sans-serif;font-size:14px;line-height:1.35;max-width:1240px;margin:0 auto;padding:0 14px 3em;color:#222}
header{display:flex;align-items:baseline;gap:1em;flex-wrap:wrap;margin:.5em 0 .2em}
h1{font-size:1.35em;margin:0} header .sub{color:#555}
nav{font-size:.9em;margin:.1em 0 .5em;color:#555} nav a{margin-right:.9em;white-space:nowrap}
h2{font-size:1.15em;border-bottom:2px solid #446;padding-bottom:.15em;margin:1.6em 0 .5em}
h2 small{font-weight:normal;color:#666;font-size:.8em}
h3{font-size:1em;margin:0 0 .3em;color:#224}
.cards{display:grid;grid-template-columns:repeat(auto-fit,minmax(330px,1fr));gap:10px}
.card{border:1px solid #ccd;border-radius:6px;padding:8px 10px;background:#fafbff;min-width:0}
.card p{margin:.25em 0}
table{border-collapse:collapse;margin:.3em 0;display:block;overflow-x:auto;max-width:100%}
th,td{border:1px solid #ddd;padding:.15em .45em;text-align:left;vertical-align:top;overflow-wrap:anywhere}
th{background:#eef;font-weight:600}
table.kv th{background:none;border:none;border-bottom:1px solid #eee;white-space:nowrap;padding-left:0;color:#446}
table.kv td{border:none;border-bottom:1px solid #eee}
.card table.kv{display:table;width:100%}
.aside{color:#666;font-size:.9em} .n{font-variant-numeric:tabular-nums}
.ok{color:#070} .stale{color:#a40} .missing{color:#888;font-style:italic}
ul.warnings{margin:.5em 0;padding:.4em .6em .4em 1.8em;background:#fff6e6;border:1px solid #eb9;border-radius:6px}
ul.warnings li{margin:.1em 0}
p.ok{margin:.5em 0;padding:.3em .6em;background:#efe;border:1px solid #aca;border-radius:6px}
code{overflow-wrap:anywhere}
#view3d{position:relative;border:1px solid #ccd;border-radius:6px;overflow:hidden}
#view3d canvas{display:block;width:100%;height:560px}
#view3d .controls{display:flex;flex-wrap:wrap;gap:.4em 1.2em;align-items:center;padding:6px 10px;background:#f3f4fa;border-bottom:1px solid #ccd}
#view3d .controls input[type=range]{width:260px}
#view3d .legend{position:absolute;right:10px;bottom:10px;background:rgba(255,255,255,.85);padding:4px 8px;border-radius:4px;font-size:.85em}
#view3d .legend canvas{width:160px;height:10px;display:block}
.figures{display:flex;flex-wrap:wrap;gap:8px}
figure{margin:0;max-width:100%;min-width:0} figure img{display:block;max-width:100%;height:auto;max-height:420px;border:1px solid #ddd}
figcaption{font-size:.8em;color:#555;max-width:620px}
details{margin:.2em 0} summary{cursor:pointer}
</style>)";

std::string figures_html(const json& manifest) {
  std::string h;
  if (!manifest.contains("figures") || manifest["figures"].empty())
    return "<p class=\"missing\">no time series yet (no simulation results in this case)</p>\n";
  h += "<div class=\"figures\">\n";
  for (const auto& f : manifest["figures"]) {
    const std::string src = std::string(kAssetsFolder) + "/" + f.value("file", "");
    h += "<figure><a href=\"" + html_escape(src) + "\"><img alt=\"" + html_escape(f.value("caption", "")) +
         "\" src=\"" + html_escape(src) + "\"></a><figcaption>" + html_escape(f.value("caption", "")) +
         "</figcaption></figure>\n";
  }
  return h + "</div>\n";
}

// Every JSON file of the case (not the driver's own state, not logs, not the assets), collapsed.
std::string all_json_html(const ReportSources& src, const fs::path& case_dir) {
  std::vector<fs::path> found;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(case_dir, ec); !ec && it != fs::end(it); it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (it->is_directory() &&
        (name == "logs" || name == kAssetsFolder || name[0] == '.' || it.depth() > 3)) {
      it.disable_recursion_pending();
      continue;
    }
    if (it->is_regular_file() && it->path().extension() == ".json" && name[0] != '.' &&
        name != "prostasim.lock.json")
      found.push_back(it->path());
  }
  std::sort(found.begin(), found.end());
  std::string h;
  for (const auto& path : found) {
    const std::string rel = fs::relative(path, case_dir).string();
    h += "<details><summary><a href=\"" + src.href(rel) + "\">" + html_escape(rel) + "</a></summary>\n";
    try {
      h += json_html(pipeline::read_json_file(path), 1);
    } catch (const std::exception& e) {
      h += "<p class=\"missing\">unreadable: " + html_escape(e.what()) + "</p>\n";
    }
    h += "</details>\n";
  }
  return h.empty() ? "<p class=\"missing\">no stage reports yet</p>\n" : h;
}

}  // namespace

fs::path write_report(const PipelineSpec& spec, const fs::path& output) {
  const fs::path target = (output.empty() ? spec.case_dir / "report.html" : fs::absolute(output)).lexically_normal();
  const fs::path assets = target.parent_path() / kAssetsFolder;
  const ReportCase rc = find_report_case(spec);
  const auto stages = report_stages(spec, target);
  const json manifest = write_assets(spec, rc, assets);
  std::vector<std::string> notes;
  for (const auto& n : manifest.value("notes", json::array())) notes.push_back(n.get<std::string>());

  // Links are relative to the page (report_files/ is beside it; case files are reached through
  // the case folder as seen from the page), so in-page anchors keep working.
  ReportSources sources(spec.case_dir, target.parent_path());
  const std::string name = spec.case_dir.filename().string();
  std::string html = "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
                     "<meta name=\"viewport\" content=\"width=device-width\"><title>ProstaSim case " +
                     html_escape(name) + "</title>" + kStyle + "</head><body>\n";
  html += "<header><h1>ProstaSim case " + html_escape(name) + "</h1><span class=\"sub\">" +
          html_escape(spec.case_dir.string()) + "</span></header>\n";
  html += "<nav><a href=\"#view\">3D view</a>\n<a href=\"#over-time\">over time</a>\n<a href=\"#stages\">stages</a>\n";
  for (const auto& s : stages)
    if (!s.writes_report) html += "<a href=\"#stage-" + html_escape(s.name) + "\">" + html_escape(s.name) + "</a>\n";
  html += "<a href=\"#json\">all JSON</a></nav>\n";
  html += summary_html(sources, rc, stages, notes);

  html += "<section id=\"view\"><h2>3D view <small>organ surfaces, the deformed mesh coloured by displacement, "
          "markers (simulated and measured), needle and tip track; drag to rotate, wheel to zoom, right-drag to "
          "pan</small></h2>\n<div id=\"view3d\"></div></section>\n";
  html += "<section id=\"over-time\"><h2>Over time <small>simulated, measured and corrected</small></h2>\n" +
          figures_html(manifest) + "</section>\n";
  html += "<section id=\"stages\"><h2>Stages</h2>\n" + stage_table_html(sources, stages) + "</section>\n";
  html += stage_sections_html(sources, rc, stages);
  html += "<section id=\"json\"><h2>All JSON outputs <small>every report a stage wrote, as written</small></h2>\n" +
          all_json_html(sources, spec.case_dir) + "</section>\n";
  // Classic scripts, not ES modules: Chromium refuses module scripts from file:// pages.
  for (const char* script : {"three.min.js", "OrbitControls.js", "scene.js", "view3d.js"})
    html += "<script src=\"" + std::string(kAssetsFolder) + "/" + script + "\"></script>\n";
  html += "</body></html>\n";
  pipeline::write_text_atomic(target, html);
  return target;
}

}  // namespace prostasim::driver
