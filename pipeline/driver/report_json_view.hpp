#pragma once
// Any JSON a stage wrote, as HTML a person can scan: key/value tables for flat objects, one row
// per entry for collections of flat objects (per organ, per marker), collapsible blocks for the
// rest. Used for the report's "every JSON file" appendix.
#include <string>

#include <nlohmann/json.hpp>

namespace prostasim::driver {

std::string html_escape(const std::string& text);
// A scalar as text: floats to 6 significant digits, strings escaped, null empty.
std::string scalar_html(const nlohmann::json& value);
std::string json_html(const nlohmann::json& value, int depth = 0);

}  // namespace prostasim::driver
