#include "report_sources.hpp"

#include <cmath>

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "report_json_view.hpp"

namespace prostasim::driver {
namespace fs = std::filesystem;
using nlohmann::json;

ReportSources::ReportSources(fs::path case_dir, const fs::path& page_dir) : case_dir_(std::move(case_dir)) {
  const fs::path up = fs::relative(case_dir_, page_dir);
  if (!up.empty() && up != ".") prefix_ = up.string() + "/";
}

std::string ReportSources::href(const std::string& case_relative) const {
  return html_escape(prefix_ + case_relative);
}

const json* ReportSources::file(const std::string& relative) {
  if (relative.empty()) return nullptr;
  auto found = files_.find(relative);
  if (found == files_.end()) {
    std::optional<json> parsed;
    const fs::path path = case_dir_ / relative;
    std::error_code ec;
    if (fs::is_regular_file(path, ec)) {
      try {
        parsed = pipeline::read_json_file(path);
      } catch (const std::exception& e) {
        problems_[relative] = e.what();
      }
    }
    found = files_.emplace(relative, std::move(parsed)).first;
  }
  return found->second ? &*found->second : nullptr;
}

const json* ReportSources::at(const std::string& relative, const std::string& pointer) {
  const json* document = file(relative);
  if (!document) return nullptr;
  try {
    const json::json_pointer p(pointer);
    if (!document->contains(p)) return nullptr;
    return &document->at(p);
  } catch (const json::exception&) {
    return nullptr;
  }
}

std::optional<double> ReportSources::number_at(const std::string& relative, const std::string& pointer) {
  const json* value = at(relative, pointer);
  if (!value || !value->is_number()) return std::nullopt;
  return value->get<double>();
}

std::string ReportSources::string_at(const std::string& relative, const std::string& pointer) {
  const json* value = at(relative, pointer);
  return value && value->is_string() ? value->get<std::string>() : std::string();
}

std::string ReportSources::number(const std::string& relative, const std::string& pointer,
                                  const std::string& format, const std::string& unit, double scale) {
  const auto value = number_at(relative, pointer);
  if (!value || !std::isfinite(*value)) return "<span class=\"missing\">n/a</span>";
  std::string shown = fmt::format(fmt::runtime("{:" + format + "}"), *value * scale);
  if (shown == "-0" || shown.rfind("-0.", 0) == 0) {
    // "-0.000" reads as a sign where there is none.
    if (std::stod(shown) == 0.0) shown = shown.substr(1);
  }
  std::string out = "<span class=\"n\" data-source=\"" + href(relative) + "\" data-pointer=\"" +
                    html_escape(pointer) + "\"";
  if (scale != 1.0) out += fmt::format(" data-scale=\"{}\"", scale);
  out += ">" + shown + "</span>";
  if (!unit.empty()) out += (unit == "%" || unit == "°" ? "" : "&nbsp;") + unit;
  return out;
}

std::string ReportSources::text(const std::string& relative, const std::string& pointer) {
  const json* value = at(relative, pointer);
  if (!value || !value->is_string()) return "<span class=\"missing\">n/a</span>";
  return "<span data-source=\"" + href(relative) + "\" data-pointer=\"" + html_escape(pointer) +
         "\">" + html_escape(value->get<std::string>()) + "</span>";
}

std::string pointer_token(const std::string& key) {
  std::string out;
  for (char c : key) {
    if (c == '~')
      out += "~0";
    else if (c == '/')
      out += "~1";
    else
      out += c;
  }
  return out;
}

}  // namespace prostasim::driver
