#include "prostasim/segmentation/organ_table.hpp"

#include <algorithm>
#include <cctype>
#include <sstream>

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::segmentation {
namespace fs = std::filesystem;

namespace {

std::string trim(const std::string& text) {
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) return {};
  const auto last = text.find_last_not_of(" \t\r\n");
  return text.substr(first, last - first + 1);
}

std::vector<std::string> split_fields(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream stream(line);
  std::string field;
  while (std::getline(stream, field, ',')) fields.push_back(trim(field));
  if (!line.empty() && line.back() == ',') fields.emplace_back();
  return fields;
}

// CSV rows after the header; blank lines and lines starting with '#' are skipped.
struct CsvRow {
  int line_number;
  std::vector<std::string> fields;
};

std::vector<CsvRow> read_csv_rows(const fs::path& path, const std::vector<std::string>& header) {
  const std::string text = pipeline::read_text_file(path);
  std::stringstream stream(text);
  std::string line;
  int line_number = 0;
  bool header_seen = false;
  std::vector<CsvRow> rows;
  while (std::getline(stream, line)) {
    ++line_number;
    if (line_number == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // UTF-8 BOM
    const std::string stripped = trim(line);
    if (stripped.empty() || stripped[0] == '#') continue;
    std::vector<std::string> fields = split_fields(stripped);
    if (!header_seen) {
      std::vector<std::string> lowered = fields;
      for (auto& f : lowered)
        std::transform(f.begin(), f.end(), f.begin(), [](unsigned char c) { return std::tolower(c); });
      std::string expected;
      for (std::size_t i = 0; i < header.size(); ++i) expected += (i ? "," : "") + header[i];
      PROSTASIM_CHECK(lowered == header, pipeline::InputError,
                      fmt::format("{}:{}: header must be \"{}\", found \"{}\"", path.string(),
                                  line_number, expected, stripped));
      header_seen = true;
      continue;
    }
    PROSTASIM_CHECK(fields.size() == header.size(), pipeline::InputError,
                    fmt::format("{}:{}: expected {} fields, found {}", path.string(), line_number,
                                header.size(), fields.size()));
    rows.push_back({line_number, std::move(fields)});
  }
  PROSTASIM_CHECK(header_seen, pipeline::InputError, fmt::format("{}: empty table (no header)", path.string()));
  return rows;
}

int parse_int(const fs::path& path, int line_number, const std::string& field, const char* what) {
  std::size_t used = 0;
  long value = 0;
  try {
    value = std::stol(field, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  PROSTASIM_CHECK(used == field.size() && !field.empty() && value >= -2147483647L &&
                      value <= 2147483647L,
                  pipeline::InputError,
                  fmt::format("{}:{}: {} \"{}\" is not an integer", path.string(), line_number, what,
                              field));
  return static_cast<int>(value);
}

bool is_snake_case_name(const std::string& name) {
  if (name.empty()) return false;
  return std::all_of(name.begin(), name.end(), [](unsigned char c) {
    return std::islower(c) || std::isdigit(c) || c == '_';
  });
}

}  // namespace

OrganTable OrganTable::read_csv(const fs::path& path) {
  OrganTable table;
  for (const CsvRow& row : read_csv_rows(path, {"id", "organ", "kind"})) {
    Organ organ;
    organ.id = parse_int(path, row.line_number, row.fields[0], "id");
    organ.name = row.fields[1];
    const std::string& kind = row.fields[2];
    PROSTASIM_CHECK(organ.id > 0, pipeline::InputError,
                    fmt::format("{}:{}: organ id {} must be positive (0 is outside the domain)",
                                path.string(), row.line_number, organ.id));
    PROSTASIM_CHECK(is_snake_case_name(organ.name), pipeline::InputError,
                    fmt::format("{}:{}: organ name \"{}\" must be snake_case", path.string(),
                                row.line_number, organ.name));
    PROSTASIM_CHECK(kind == "soft" || kind == "rigid", pipeline::InputError,
                    fmt::format("{}:{}: kind \"{}\" must be soft or rigid", path.string(),
                                row.line_number, kind));
    organ.kind = kind == "soft" ? OrganKind::soft : OrganKind::rigid;
    PROSTASIM_CHECK(!table.find_by_id(organ.id), pipeline::InputError,
                    fmt::format("{}:{}: organ id {} appears twice", path.string(), row.line_number,
                                organ.id));
    PROSTASIM_CHECK(!table.find_by_name(organ.name), pipeline::InputError,
                    fmt::format("{}:{}: organ \"{}\" appears twice", path.string(), row.line_number,
                                organ.name));
    table.add(std::move(organ));
  }
  PROSTASIM_CHECK(!table.organs().empty(), pipeline::InputError,
                  fmt::format("{}: the organ table lists no organ", path.string()));
  return table;
}

void OrganTable::write_csv(const fs::path& path) const {
  std::string text = "id,organ,kind\n";
  for (const Organ& organ : organs_) {
    text += fmt::format("{},{},{}\n", organ.id, organ.name,
                        organ.kind == OrganKind::soft ? "soft" : "rigid");
  }
  pipeline::write_text_atomic(path, text);
}

const Organ* OrganTable::find_by_id(int id) const {
  for (const Organ& organ : organs_)
    if (organ.id == id) return &organ;
  return nullptr;
}

const Organ* OrganTable::find_by_name(const std::string& name) const {
  for (const Organ& organ : organs_)
    if (organ.name == name) return &organ;
  return nullptr;
}

void OrganTable::add(Organ organ) {
  PROSTASIM_CHECK(!find_by_id(organ.id) && !find_by_name(organ.name), pipeline::InternalError,
                  fmt::format("organ {} ({}) is already in the table", organ.name, organ.id));
  organs_.push_back(std::move(organ));
}

LabelMapping LabelMapping::read_csv(const fs::path& path) {
  LabelMapping mapping;
  for (const CsvRow& row : read_csv_rows(path, {"label", "organ"})) {
    const int label = parse_int(path, row.line_number, row.fields[0], "label");
    const std::string& organ = row.fields[1];
    PROSTASIM_CHECK(label != 0, pipeline::InputError,
                    fmt::format("{}:{}: label 0 is the background and cannot be an organ",
                                path.string(), row.line_number));
    PROSTASIM_CHECK(is_snake_case_name(organ), pipeline::InputError,
                    fmt::format("{}:{}: organ name \"{}\" must be snake_case", path.string(),
                                row.line_number, organ));
    PROSTASIM_CHECK(mapping.organ_of_label.count(label) == 0, pipeline::InputError,
                    fmt::format("{}:{}: label {} appears twice", path.string(), row.line_number,
                                label));
    mapping.organ_of_label[label] = organ;
  }
  PROSTASIM_CHECK(!mapping.organ_of_label.empty(), pipeline::InputError,
                  fmt::format("{}: the label table maps no label", path.string()));
  return mapping;
}

}  // namespace prostasim::segmentation
