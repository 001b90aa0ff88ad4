#include "prostasim/pipeline/csv_table.hpp"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::pipeline {
namespace {
std::string trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string::npos) return "";
  const auto last = s.find_last_not_of(" \t\r");
  return s.substr(first, last - first + 1);
}

std::vector<std::string> split_line(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  std::istringstream stream(line);
  while (std::getline(stream, cell, ',')) cells.push_back(trim(cell));
  if (!line.empty() && line.back() == ',') cells.emplace_back();
  return cells;
}
}  // namespace

CsvTable::CsvTable(std::vector<std::string> columns) : columns_(std::move(columns)) {}

CsvTable CsvTable::read(const std::filesystem::path& path) {
  return from_text(read_text_file(path), path.string());
}

CsvTable CsvTable::from_text(const std::string& text, const std::string& source_name) {
  CsvTable table;
  table.source_ = source_name;
  std::istringstream stream(text);
  std::string line;
  int line_number = 0;
  bool have_header = false;
  while (std::getline(stream, line)) {
    ++line_number;
    const std::string content = trim(line);
    if (content.empty() || content[0] == '#') continue;
    auto cells = split_line(content);
    if (!have_header) {
      table.columns_ = std::move(cells);
      have_header = true;
      continue;
    }
    PROSTASIM_CHECK(cells.size() == table.columns_.size(), InputError,
                    fmt::format("{}:{}: {} cells, but the header has {} columns", source_name,
                                line_number, cells.size(), table.columns_.size()));
    table.rows_.push_back(std::move(cells));
    table.line_numbers_.push_back(line_number);
  }
  PROSTASIM_CHECK(have_header, InputError, fmt::format("{}: empty CSV, no header row", source_name));
  return table;
}

bool CsvTable::has_column(const std::string& name) const {
  for (const auto& column : columns_)
    if (column == name) return true;
  return false;
}

void CsvTable::require_columns(const std::vector<std::string>& names) const {
  std::vector<std::string> missing;
  for (const auto& name : names)
    if (!has_column(name)) missing.push_back(name);
  PROSTASIM_CHECK(missing.empty(), InputError,
                  fmt::format("{}: missing column(s) {} (has: {})", source_,
                              fmt::join(missing, ", "), fmt::join(columns_, ", ")));
}

std::size_t CsvTable::column_index(const std::string& name) const {
  for (std::size_t i = 0; i < columns_.size(); ++i)
    if (columns_[i] == name) return i;
  throw InputError(fmt::format("{}: no column '{}'", source_, name));
}

std::string CsvTable::location(std::size_t row) const {
  return row < line_numbers_.size() ? fmt::format("{}:{}", source_, line_numbers_[row])
                                    : fmt::format("{} row {}", source_, row + 1);
}

const std::string& CsvTable::text(std::size_t row, const std::string& column) const {
  PROSTASIM_CHECK(row < rows_.size(), InternalError, fmt::format("{}: no row {}", source_, row));
  return rows_[row][column_index(column)];
}

double CsvTable::number(std::size_t row, const std::string& column) const {
  const std::string& cell = text(row, column);
  char* end = nullptr;
  const double value = std::strtod(cell.c_str(), &end);
  PROSTASIM_CHECK(!cell.empty() && end && *end == '\0' && std::isfinite(value), InputError,
                  fmt::format("{}: column {}: '{}' is not a finite number", location(row), column,
                              cell));
  return value;
}

long CsvTable::integer(std::size_t row, const std::string& column) const {
  const std::string& cell = text(row, column);
  long value = 0;
  const auto result = std::from_chars(cell.data(), cell.data() + cell.size(), value);
  PROSTASIM_CHECK(result.ec == std::errc() && result.ptr == cell.data() + cell.size(), InputError,
                  fmt::format("{}: column {}: '{}' is not an integer", location(row), column, cell));
  return value;
}

void CsvTable::add_row(std::vector<std::string> cells) {
  PROSTASIM_CHECK(cells.size() == columns_.size(), InternalError,
                  fmt::format("row of {} cells for {} columns", cells.size(), columns_.size()));
  rows_.push_back(std::move(cells));
  line_numbers_.push_back(static_cast<int>(rows_.size()) + 1);
}

std::string CsvTable::to_text() const {
  std::string out = fmt::format("{}\n", fmt::join(columns_, ","));
  for (const auto& row : rows_) out += fmt::format("{}\n", fmt::join(row, ","));
  return out;
}

void CsvTable::write(const std::filesystem::path& path) const { write_text_atomic(path, to_text()); }

std::string format_number(double value) {
  for (int precision = 6; precision <= 17; ++precision) {
    const std::string text = fmt::format("{:.{}g}", value, precision);
    if (std::strtod(text.c_str(), nullptr) == value) return text;
  }
  return fmt::format("{:.17g}", value);
}

}  // namespace prostasim::pipeline
