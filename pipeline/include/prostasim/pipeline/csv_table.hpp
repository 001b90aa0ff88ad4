#pragma once
// Small CSV tables with a header row: the exchange format for markers, tip trajectories and
// tables in data/. Column names carry units (x_mm, time_s). Errors name the file and the line.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace prostasim::pipeline {

class CsvTable {
 public:
  // Reads a comma-separated file; '#' lines and blank lines are skipped. InputError on a ragged
  // row, an empty file or a missing header.
  static CsvTable read(const std::filesystem::path& path);
  static CsvTable from_text(const std::string& text, const std::string& source_name);

  explicit CsvTable(std::vector<std::string> columns = {});
  const std::vector<std::string>& columns() const { return columns_; }
  std::size_t row_count() const { return rows_.size(); }
  bool has_column(const std::string& name) const;
  // InputError naming the file and the missing columns.
  void require_columns(const std::vector<std::string>& names) const;

  const std::string& text(std::size_t row, const std::string& column) const;
  // InputError naming file, line and column when the cell is not a finite number.
  double number(std::size_t row, const std::string& column) const;
  long integer(std::size_t row, const std::string& column) const;

  void add_row(std::vector<std::string> cells);
  std::string to_text() const;
  void write(const std::filesystem::path& path) const;  // atomic
  const std::string& source() const { return source_; }
  // "file:line" of a data row, for messages about its content.
  std::string location(std::size_t row) const;

 private:
  std::size_t column_index(const std::string& name) const;

  std::string source_ = "<memory>";
  std::vector<std::string> columns_;
  std::vector<std::vector<std::string>> rows_;
  std::vector<int> line_numbers_;
};

// Formats a double with enough digits to round-trip (17 significant) but without noise for
// short values ("0.5", not "0.50000000000000000").
std::string format_number(double value);

}  // namespace prostasim::pipeline
