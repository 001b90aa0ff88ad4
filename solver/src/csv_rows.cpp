#include "csv_rows.hpp"

#include <cstdlib>
#include <fstream>
#include <sstream>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::csv {
namespace {

std::string trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) return "";
  const auto last = s.find_last_not_of(" \t\r\n");
  return s.substr(first, last - first + 1);
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream stream(line);
  std::string field;
  while (std::getline(stream, field, ',')) fields.push_back(trim(field));
  if (!line.empty() && line.back() == ',') fields.emplace_back();
  return fields;
}

}  // namespace

int Table::column(const std::string& name) const {
  for (std::size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return static_cast<int>(i);
  return -1;
}

Table read_table(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw InputError("cannot read " + path.string());
  Table table;
  std::string line;
  int number = 0;
  bool have_header = false;
  while (std::getline(in, line)) {
    ++number;
    const std::string content = trim(line);
    if (content.empty() || content[0] == '#') continue;
    if (!have_header) {
      table.header = split(content);
      have_header = true;
      continue;
    }
    table.rows.push_back(Row{number, split(content)});
  }
  if (!have_header) throw InputError(path.string() + ": empty file, expected a CSV header");
  return table;
}

double parse_double(const std::string& text, const std::filesystem::path& path, int line,
                    const std::string& column) {
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size())
    throw InputError(path.string() + ":" + std::to_string(line) + ": column " + column +
                     ": not a number: '" + text + "'");
  return value;
}

}  // namespace prostasim::csv
