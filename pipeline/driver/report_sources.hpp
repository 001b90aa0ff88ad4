#pragma once
// The case's JSON reports as the page reads them, and numbers written into the page tied to
// where they came from: every figure carries data-source (the file, relative to the case) and
// data-pointer (an RFC 6901 JSON pointer), both as seen from the page, so a reader, and the browser test, can check it
// against the file.
#include <filesystem>
#include <map>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

namespace prostasim::driver {

class ReportSources {
 public:
  // `page_dir`: where the page is; links and data-source are written relative to it.
  ReportSources(std::filesystem::path case_dir, const std::filesystem::path& page_dir);

  // The parsed file (relative to the case), or nullptr when absent or unreadable.
  const nlohmann::json* file(const std::string& relative);
  // The value at a JSON pointer in that file, or nullptr.
  const nlohmann::json* at(const std::string& relative, const std::string& pointer);
  std::optional<double> number_at(const std::string& relative, const std::string& pointer);
  std::string string_at(const std::string& relative, const std::string& pointer);

  // <span data-source data-pointer>formatted</span> plus the unit; "n/a" when missing.
  // `format` is a fmt spec without braces (".3f", ".3g", ".0f"); `scale` multiplies for display
  // (e.g. 100 for a fraction shown in percent) and is written as data-scale.
  std::string number(const std::string& relative, const std::string& pointer,
                     const std::string& format, const std::string& unit = "", double scale = 1.0);
  // A string value, tied the same way (escaped).
  std::string text(const std::string& relative, const std::string& pointer);

  // Files that exist but could not be parsed, with why.
  const std::map<std::string, std::string>& problems() const { return problems_; }
  const std::filesystem::path& case_dir() const { return case_dir_; }
  // A case file as an escaped href from the page.
  std::string href(const std::string& case_relative) const;

 private:
  std::filesystem::path case_dir_;
  std::string prefix_;  // the case folder seen from the page ("" or "../case/")
  std::map<std::string, std::optional<nlohmann::json>> files_;
  std::map<std::string, std::string> problems_;
};

// A JSON pointer token (escapes ~ and /).
std::string pointer_token(const std::string& key);

}  // namespace prostasim::driver
