#include "prostasim/segmentation/label_map_reader.hpp"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <map>
#include <set>

#include <fmt/format.h>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/label_cleaning.hpp"
#include "prostasim/segmentation/nifti_io.hpp"

namespace prostasim::segmentation {
namespace fs = std::filesystem;

namespace {

constexpr const char* kIgnoreUnmappedHint =
    "--ignore-unmapped (pipeline.toml: [stages.segment.parameters] ignore_unmapped = true)";
constexpr const char* kLabelTableHint =
    "--label-table (pipeline.toml: [stages.segment.inputs] label_table)";

std::string lowercase(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return text;
}

bool ends_with(const std::string& text, const std::string& suffix) {
  return text.size() > suffix.size() &&
         text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
}

bool starts_with_nrrd_magic(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  char magic[7] = {};
  in.read(magic, sizeof(magic));
  return in.gcount() == 7 && std::string(magic, 7) == "NRRD000";
}

std::string quoted_list(const std::vector<std::string>& names, std::size_t shown = 12) {
  std::string list;
  for (std::size_t n = 0; n < names.size() && n < shown; ++n) {
    list += fmt::format("{}\"{}\"", n ? ", " : "", names[n]);
  }
  if (names.size() > shown) list += fmt::format(", ... ({} in all)", names.size());
  return list;
}

std::string segment_name_list(const std::vector<SlicerSegment>& segments) {
  std::vector<std::string> names;
  for (const SlicerSegment& s : segments) names.push_back(s.name);
  return quoted_list(names);
}

std::string strip_utf8_bom(std::string text) {
  if (text.rfind("\xEF\xBB\xBF", 0) == 0) text.erase(0, 3);
  return text;
}

const Organ* organ_by_normalized_name(const OrganTable& organs, const std::string& name) {
  for (const Organ& organ : organs.organs())
    if (normalized_segment_name(organ.name) == name) return &organ;
  return nullptr;
}

void refuse_unmapped_segments(const fs::path& labels_path, const std::string& table_name,
                              const std::vector<std::string>& unmapped) {
  throw pipeline::InputError(fmt::format(
      "{}: segment{} {} {} not in the label table {}: add a row \"<segment name>,<organ>\" for "
      "each, or pass {} to leave them outside the model",
      labels_path.string(), unmapped.size() == 1 ? "" : "s", quoted_list(unmapped),
      unmapped.size() == 1 ? "is" : "are", table_name, kIgnoreUnmappedHint));
}

// No table: segment names that are organ names map onto those organs.
LabelMapping mapping_by_segment_names(const fs::path& labels_path,
                                      const std::vector<SlicerSegment>& segments,
                                      const OrganTable& organs, const std::string& organs_name,
                                      bool ignore_unmapped) {
  LabelMapping mapping;
  std::vector<std::string> unmapped;
  for (const SlicerSegment& segment : segments) {
    const Organ* organ = organ_by_normalized_name(organs, normalized_segment_name(segment.name));
    if (organ) {
      mapping.organ_of_label[segment.flattened_label] = organ->name;
    } else {
      unmapped.push_back(segment.name);
    }
  }
  std::vector<std::string> organ_names;
  for (const Organ& organ : organs.organs()) organ_names.push_back(organ.name);
  if (mapping.organ_of_label.empty()) {
    throw pipeline::InputError(fmt::format(
        "{}: no segment name ({}) is the name of an organ ({}); name the segments after organs "
        "in Slicer, or give a segment,organ table with {} (example: "
        "data/label_tables/slicer_segmentation.csv)",
        labels_path.string(), segment_name_list(segments), quoted_list(organ_names),
        kLabelTableHint));
  }
  if (!unmapped.empty() && !ignore_unmapped) {
    refuse_unmapped_segments(labels_path, organs_name + " (organ names, no label table given)",
                             unmapped);
  }
  return mapping;
}

LabelMapping mapping_from_segment_table(const fs::path& labels_path, const fs::path& table_path,
                                        const pipeline::CsvTable& table,
                                        const std::vector<SlicerSegment>& segments,
                                        bool ignore_unmapped) {
  std::map<std::string, const SlicerSegment*> segment_by_name;
  for (const SlicerSegment& segment : segments) {
    const std::string key = normalized_segment_name(segment.name);
    const auto [it, inserted] = segment_by_name.emplace(key, &segment);
    if (!inserted) {
      throw pipeline::InputError(fmt::format("{}: segments {} and {} are both named \"{}\"; a segment,organ "
                                   "table cannot tell them apart (rename one in Slicer)",
                                   labels_path.string(), it->second->index, segment.index,
                                   segment.name));
    }
  }
  LabelMapping mapping;
  std::set<std::string> seen;
  std::set<int> mapped_segments;
  std::vector<std::string> table_names;
  for (std::size_t row = 0; row < table.row_count(); ++row) {
    // The header matched case-insensitively: read the cells by position.
    const std::string& name = table.text(row, table.columns()[0]);
    const std::string& organ = table.text(row, table.columns()[1]);
    const std::string key = normalized_segment_name(name);
    PROSTASIM_CHECK(!key.empty(), pipeline::InputError,
                    fmt::format("{}: empty segment name", table.location(row)));
    PROSTASIM_CHECK(!organ.empty() && std::all_of(organ.begin(), organ.end(), [](unsigned char c) {
                      return std::islower(c) || std::isdigit(c) || c == '_';
                    }),
                    pipeline::InputError,
                    fmt::format("{}: organ name \"{}\" must be snake_case (see data/organs.csv)",
                                table.location(row), organ));
    PROSTASIM_CHECK(seen.insert(key).second, pipeline::InputError,
                    fmt::format("{}: segment \"{}\" appears twice", table.location(row), name));
    table_names.push_back(name);
    const auto it = segment_by_name.find(key);
    if (it == segment_by_name.end()) continue;  // a segment of another file the table serves
    mapping.organ_of_label[it->second->flattened_label] = organ;
    mapped_segments.insert(it->second->index);
  }
  if (mapping.organ_of_label.empty()) {
    throw pipeline::InputError(fmt::format(
        "{}: none of the segment names of the label table {} ({}) is a segment of this "
        "file, whose segments are {}; is it the right table?",
        labels_path.string(), table_path.string(), quoted_list(table_names),
        segment_name_list(segments)));
  }
  std::vector<std::string> unmapped;
  for (const SlicerSegment& segment : segments)
    if (!mapped_segments.count(segment.index)) unmapped.push_back(segment.name);
  if (!unmapped.empty() && !ignore_unmapped) {
    refuse_unmapped_segments(labels_path, table_path.string(), unmapped);
  }
  return mapping;
}

}  // namespace

std::string normalized_segment_name(const std::string& name) {
  std::string out;
  bool gap = false;
  for (unsigned char c : name) {
    if (std::isspace(c) || c == '_' || c == '-') {
      gap = !out.empty();
      continue;
    }
    if (gap) out += ' ';
    gap = false;
    out += static_cast<char>(std::tolower(c));
  }
  return out;
}

std::string to_string(LabelFileFormat format) {
  switch (format) {
    case LabelFileFormat::nifti: return "NIfTI";
    case LabelFileFormat::nrrd: return "NRRD";
    case LabelFileFormat::slicer_segmentation: return "3D Slicer segmentation (.seg.nrrd)";
  }
  return "unknown";
}

LabelFileFormat label_file_format(const fs::path& path) {
  std::error_code ec;
  PROSTASIM_CHECK(fs::exists(path, ec), pipeline::InputError, fmt::format("{}: file not found", path.string()));
  PROSTASIM_CHECK(fs::is_regular_file(path, ec), pipeline::InputError,
                  fmt::format("{}: is not a regular file", path.string()));
  const std::string name = lowercase(path.filename().string());
  if (ends_with(name, ".nii") || ends_with(name, ".nii.gz") || ends_with(name, ".hdr") ||
      ends_with(name, ".hdr.gz") || ends_with(name, ".img") || ends_with(name, ".img.gz")) {
    return LabelFileFormat::nifti;
  }
  if (ends_with(name, ".seg.nrrd")) return LabelFileFormat::slicer_segmentation;
  if (ends_with(name, ".nrrd") || ends_with(name, ".nhdr") || starts_with_nrrd_magic(path)) {
    return read_nrrd_header(path).is_slicer_segmentation ? LabelFileFormat::slicer_segmentation
                                                         : LabelFileFormat::nrrd;
  }
  throw pipeline::InputError(fmt::format("{}: the file name does not say the format; label maps are read "
                               "from .nii, .nii.gz (NIfTI), .nrrd, .nhdr (NRRD) and .seg.nrrd "
                               "(3D Slicer segmentation)",
                               path.string()));
}

LabelImage read_label_volume(const fs::path& path) {
  switch (label_file_format(path)) {
    case LabelFileFormat::nifti: return read_label_image(path);
    case LabelFileFormat::nrrd: return read_nrrd_label_image(path);
    case LabelFileFormat::slicer_segmentation: return read_slicer_segmentation(path).labels;
  }
  throw pipeline::InternalError("unknown label file format");
}

std::vector<SlicerSegment> segments_of(const fs::path& labels_path) {
  if (label_file_format(labels_path) != LabelFileFormat::slicer_segmentation) return {};
  return read_slicer_segment_list(labels_path);
}

nlohmann::json describe_label_source(const fs::path& labels_path) {
  const LabelFileFormat format = label_file_format(labels_path);
  nlohmann::json out = {{"file", labels_path.string()}, {"format", to_string(format)}};
  if (format == LabelFileFormat::nifti) return out;
  const NrrdHeaderInfo header = read_nrrd_header(labels_path);
  out["space"] = header.space;
  out["frame_source"] = header.frame_source;
  out["encoding"] = header.encoding;
  if (format != LabelFileFormat::slicer_segmentation) return out;
  const SlicerSegmentation segmentation = read_slicer_segmentation(labels_path);
  nlohmann::json segments = nlohmann::json::array();
  for (const SlicerSegment& s : segmentation.segments) {
    segments.push_back({{"index", s.index},
                        {"name", s.name},
                        {"layer", s.layer},
                        {"label_value", s.label_value},
                        {"flattened_label", s.flattened_label},
                        {"voxel_count", s.voxel_count},
                        {"voxels_taken_by_later_segments", s.voxels_overridden}});
  }
  out["layers"] = segmentation.header.layer_count;
  out["segments"] = segments;
  out["overlap_voxel_count"] = segmentation.overlap_voxel_count;
  out["overlap_rule"] = "the segment listed last in the file wins";
  return out;
}

LabelMapping label_mapping_for(const fs::path& labels_path, const fs::path& label_table_path,
                               const OrganTable& organs, bool ignore_unmapped) {
  const bool slicer = label_file_format(labels_path) == LabelFileFormat::slicer_segmentation;
  const std::vector<SlicerSegment> segments = slicer ? segments_of(labels_path)
                                                     : std::vector<SlicerSegment>{};
  if (label_table_path.empty()) {
    if (slicer) {
      return mapping_by_segment_names(labels_path, segments, organs, "the organ table",
                                      ignore_unmapped);
    }
    LabelMapping canonical;
    for (const Organ& organ : organs.organs()) canonical.organ_of_label[organ.id] = organ.name;
    return canonical;
  }
  const pipeline::CsvTable table =
      pipeline::CsvTable::from_text(strip_utf8_bom(pipeline::read_text_file(label_table_path)), label_table_path.string());
  std::vector<std::string> columns;
  for (const std::string& column : table.columns()) columns.push_back(lowercase(column));
  if (columns == std::vector<std::string>{"label", "organ"}) {
    PROSTASIM_CHECK(!slicer, pipeline::InputError,
                    fmt::format("{}: a label,organ table maps label values, but {} is a 3D Slicer "
                                "segmentation whose segments are known by name ({}); write a "
                                "segment,organ table instead (example: "
                                "data/label_tables/slicer_segmentation.csv)",
                                label_table_path.string(), labels_path.string(),
                                segment_name_list(segments)));
    return LabelMapping::read_csv(label_table_path);
  }
  if (columns == std::vector<std::string>{"segment", "organ"}) {
    PROSTASIM_CHECK(slicer, pipeline::InputError,
                    fmt::format("{}: a segment,organ table maps 3D Slicer segment names, but {} is "
                                "a {} label map without segment names; write a label,organ table "
                                "(example: data/label_tables/phantom.csv)",
                                label_table_path.string(), labels_path.string(),
                                to_string(label_file_format(labels_path))));
    return mapping_from_segment_table(labels_path, label_table_path, table, segments,
                                      ignore_unmapped);
  }
  throw pipeline::InputError(fmt::format("{}: the header must be \"label,organ\" (label values) or "
                               "\"segment,organ\" (3D Slicer segment names), found \"{}\"",
                               label_table_path.string(), fmt::join(table.columns(), ",")));
}

LabelImage read_canonical_labels(const std::filesystem::path& labels_path,
                                 const std::filesystem::path& label_table_path,
                                 const OrganTable& organs, const std::filesystem::path& organs_path,
                                 bool ignore_unmapped, nlohmann::json& report) {
  const LabelImage raw = read_label_volume(labels_path);
  const LabelMapping mapping = label_mapping_for(labels_path, label_table_path, organs, ignore_unmapped);
  MappingReport mapping_report;
  LabelImage canonical = map_to_canonical(raw, mapping, organs, ignore_unmapped, labels_path.string(),
                                          (label_table_path.empty() ? organs_path : label_table_path).string(),
                                          mapping_report);
  report["mapping"] = to_json(mapping_report);
  report["source"] = describe_label_source(labels_path);
  return canonical;
}

}  // namespace prostasim::segmentation
