#pragma once
// Minimal reader for the project's small comma-separated tables (no quoting needed in them).
#include <filesystem>
#include <string>
#include <vector>

namespace prostasim::csv {

struct Row {
  int line = 0;  // 1-based line number in the file, for error messages
  std::vector<std::string> fields;
};

struct Table {
  std::vector<std::string> header;
  std::vector<Row> rows;
  int column(const std::string& name) const;  // -1 when absent
};

// Throws InputError naming the file when it cannot be read or has no header. Blank lines and
// lines starting with '#' are skipped; fields are trimmed.
Table read_table(const std::filesystem::path& path);

// Parses a double; throws InputError naming file, line and column on failure.
double parse_double(const std::string& text, const std::filesystem::path& path, int line,
                    const std::string& column);

}  // namespace prostasim::csv
