#include "prostasim/segmentation/nrrd_io.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <regex>
#include <sstream>
#include <type_traits>

#include <fmt/format.h>
#include <teem/nrrd.h>

#include "compressed_payload.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::segmentation {
namespace fs = std::filesystem;

namespace {

struct NrrdDeleter {
  void operator()(Nrrd* nrrd) const { nrrdNuke(nrrd); }
};
struct NrrdIoStateDeleter {
  void operator()(NrrdIoState* state) const { nrrdIoStateNix(state); }
};
struct FileCloser {
  void operator()(std::FILE* file) const { std::fclose(file); }
};
using NrrdPtr = std::unique_ptr<Nrrd, NrrdDeleter>;
using NrrdIoStatePtr = std::unique_ptr<NrrdIoState, NrrdIoStateDeleter>;
using FilePtr = std::unique_ptr<std::FILE, FileCloser>;

[[noreturn]] void refuse(const fs::path& path, const std::string& problem) {
  throw pipeline::InputError(fmt::format("{}: {}", path.string(), problem));
}

// teem reports a stack of "[nrrd] function: message" lines, outermost first; the innermost says
// what is wrong with the file. One line of it, without the function name, goes into our message.
std::string teem_error() {
  char* text = biffGetDone(NRRD);
  std::string all = text ? text : "";
  std::free(text);
  std::string innermost;
  std::stringstream lines(all);
  std::string line;
  while (std::getline(lines, line)) {
    const auto colon = line.find(": ");
    std::string message = colon == std::string::npos ? line : line.substr(colon + 2);
    const auto last = message.find_last_not_of(" \t\r");
    message = last == std::string::npos ? "" : message.substr(0, last + 1);
    if (!message.empty()) innermost = message;
  }
  return innermost.empty() ? "teem cannot read it" : innermost;
}

// The spatial layout of a loaded (or header-only) NRRD: which axes are the 3 spatial ones and
// which (if any) holds layers, with the element strides to walk them.
struct AxisLayout {
  std::array<unsigned, 3> spatial{0, 1, 2};
  std::array<std::int64_t, 3> spatial_stride{1, 1, 1};
  int layer_axis = -1;
  std::int64_t layer_stride = 0;
  std::int64_t layer_count = 1;
};

struct Inspection {
  NrrdHeaderInfo info;
  AxisLayout layout;
};

bool is_spatial_kind(int kind) {
  return kind == nrrdKindUnknown || kind == nrrdKindDomain || kind == nrrdKindSpace;
}

double millimetres_per_unit(const fs::path& path, const char* unit) {
  if (unit == nullptr || *unit == '\0') return 1.0;
  std::string u(unit);
  std::transform(u.begin(), u.end(), u.begin(), [](unsigned char c) { return std::tolower(c); });
  if (u == "mm" || u == "millimeter" || u == "millimeters" || u == "millimetre") return 1.0;
  if (u == "m" || u == "meter" || u == "meters" || u == "metre") return 1000.0;
  if (u == "um" || u == "micron" || u == "microns" || u == "micrometer") return 0.001;
  refuse(path, fmt::format("space units \"{}\" are not a length unit this reader knows (mm, m, "
                           "um)",
                           unit));
}

// Rows 0 and 1 of an LPS (or x of an LAS) frame point the other way in RAS.
Eigen::Vector3d ras_sign_of(int space) {
  switch (space) {
    case nrrdSpaceLeftPosteriorSuperior: return {-1.0, -1.0, 1.0};
    case nrrdSpaceLeftAnteriorSuperior: return {-1.0, 1.0, 1.0};
    default: return {1.0, 1.0, 1.0};
  }
}

std::string space_name(int space) {
  return space == nrrdSpaceUnknown ? std::string() : std::string(airEnumStr(nrrdSpace, space));
}

AxisLayout find_axis_layout(const fs::path& path, const Nrrd& nrrd) {
  const unsigned dim = nrrd.dim;
  if (dim != 3 && dim != 4) {
    refuse(path, fmt::format("has {} axes; a label map is 3-D (or 4-D with segment layers)", dim));
  }
  std::vector<unsigned> spatial;
  std::vector<unsigned> other;
  for (unsigned a = 0; a < dim; ++a) {
    const bool spatial_axis = nrrd.spaceDim > 0
                                  ? nrrdSpaceVecExists(nrrd.spaceDim, nrrd.axis[a].spaceDirection)
                                  : is_spatial_kind(nrrd.axis[a].kind);
    (spatial_axis ? spatial : other).push_back(a);
  }
  if (dim == 4 && nrrd.spaceDim == 0 && spatial.size() == 4) {
    refuse(path, "is 4-D and no axis is marked as a list of layers (kinds: list domain domain "
                 "domain)");
  }
  if (spatial.size() != 3 || other.size() + 3 != dim) {
    refuse(path, fmt::format("has {} spatial axes and {} other axes; expected 3 spatial axes (and "
                             "at most one axis of segment layers)",
                             spatial.size(), other.size()));
  }
  AxisLayout layout;
  std::array<std::int64_t, NRRD_DIM_MAX> stride{};
  std::int64_t running = 1;
  for (unsigned a = 0; a < dim; ++a) {
    stride[a] = running;
    running *= static_cast<std::int64_t>(nrrd.axis[a].size);
  }
  for (int s = 0; s < 3; ++s) {
    layout.spatial[s] = spatial[s];
    layout.spatial_stride[s] = stride[spatial[s]];
  }
  if (!other.empty()) {
    layout.layer_axis = static_cast<int>(other[0]);
    layout.layer_stride = stride[other[0]];
    layout.layer_count = static_cast<std::int64_t>(nrrd.axis[other[0]].size);
  }
  return layout;
}

ImageGeometry find_geometry(const fs::path& path, const Nrrd& nrrd, const AxisLayout& layout,
                            std::string& frame_source) {
  ImageGeometry geometry;
  for (int s = 0; s < 3; ++s) geometry.dims[s] = static_cast<std::int64_t>(nrrd.axis[layout.spatial[s]].size);
  Eigen::Matrix4d affine = Eigen::Matrix4d::Identity();
  int space = nrrd.space;
  if (nrrd.spaceDim > 0) {
    if (space != nrrdSpaceRightAnteriorSuperior && space != nrrdSpaceLeftPosteriorSuperior &&
        space != nrrdSpaceLeftAnteriorSuperior) {
      const std::string named = space == nrrdSpaceUnknown
                                    ? fmt::format("a {}-D space without a name", nrrd.spaceDim)
                                    : fmt::format("space \"{}\"", space_name(space));
      refuse(path, fmt::format("{} has no patient orientation; accepted spaces are "
                               "right-anterior-superior, left-posterior-superior and "
                               "left-anterior-superior (save the file from 3D Slicer, or set "
                               "its \"space\" field)",
                               named));
    }
    for (int s = 0; s < 3; ++s) {
      const double* direction = nrrd.axis[layout.spatial[s]].spaceDirection;
      for (int r = 0; r < 3; ++r) {
        affine(r, s) = direction[r] * millimetres_per_unit(path, nrrd.spaceUnits[r]);
      }
    }
    const bool has_origin = nrrdSpaceVecExists(nrrd.spaceDim, nrrd.spaceOrigin);
    for (int r = 0; r < 3; ++r) {
      affine(r, 3) = has_origin ? nrrd.spaceOrigin[r] * millimetres_per_unit(path, nrrd.spaceUnits[r])
                                : 0.0;
    }
    frame_source = fmt::format("space directions{} in {}", has_origin ? " and origin" : " (no origin: 0)",
                               space_name(space));
  } else {
    // No space: ITK (and so 3D Slicer) takes the spacings as an axis-aligned LPS frame, the
    // origin from cell-centred axis mins when they are given.
    space = nrrdSpaceLeftPosteriorSuperior;
    for (int s = 0; s < 3; ++s) {
      const double spacing = nrrd.axis[layout.spatial[s]].spacing;
      if (!(std::isfinite(spacing) && spacing != 0.0)) {
        refuse(path, fmt::format("has neither \"space directions\" nor a spacing for axis {}: the "
                                 "voxel size is unknown (add \"space directions\" or \"spacings\")",
                                 layout.spatial[s]));
      }
      affine(s, s) = spacing;
    }
    double origin[NRRD_DIM_MAX];
    unsigned axes[3] = {layout.spatial[0], layout.spatial[1], layout.spatial[2]};
    const int status = nrrdOriginCalculate(&nrrd, axes, 3, nrrdCenterCell, origin);
    const bool has_origin = status == nrrdOriginStatusOkay;
    for (int r = 0; r < 3; ++r) affine(r, 3) = has_origin ? origin[r] : 0.0;
    frame_source = has_origin ? "spacings and axis mins, read as LPS (no space field)"
                              : "spacings, origin 0, read as LPS (no space field)";
  }
  const Eigen::Vector3d sign = ras_sign_of(space);
  for (int r = 0; r < 3; ++r) affine.row(r) *= sign[r];
  const Eigen::Matrix3d linear = affine.topLeftCorner<3, 3>();
  if (!affine.allFinite() || !(std::abs(linear.determinant()) > 0.0)) {
    refuse(path, "the space directions are singular or not finite (two axes point the same way, "
                 "or one has zero length)");
  }
  geometry.voxel_to_world = affine;
  for (int a = 0; a < 3; ++a) geometry.spacing_mm[a] = linear.col(a).norm();
  return geometry;
}

// "Segment<N>_<field>", as Slicer names the per-segment header fields.
const std::regex& segment_key_pattern() {
  static const std::regex pattern(R"(Segment([0-9]+)_[A-Za-z]+)");
  return pattern;
}

bool has_segment_fields(const Nrrd& nrrd) {
  const unsigned n = nrrdKeyValueSize(&nrrd);
  for (unsigned k = 0; k < n; ++k) {
    char* key = nullptr;
    char* value = nullptr;
    nrrdKeyValueIndex(&nrrd, &key, &value, k);
    const bool segment = key != nullptr && std::regex_match(key, segment_key_pattern());
    std::free(key);
    std::free(value);
    if (segment) return true;
  }
  return false;
}

Inspection inspect(const fs::path& path, const Nrrd& nrrd, const NrrdIoState& io,
                   const NrrdReadLimits& limits) {
  Inspection result;
  NrrdHeaderInfo& info = result.info;
  if (nrrd.type == nrrdTypeBlock || nrrd.type == nrrdTypeUnknown) {
    refuse(path, "voxel type \"block\" (opaque bytes) is not a label value type");
  }
  info.type_name = airEnumStr(nrrdType, nrrd.type);
  info.encoding = io.encoding != nullptr ? io.encoding->name : "unknown";
  info.dimension = static_cast<int>(nrrd.dim);
  std::int64_t product = 1;
  for (unsigned a = 0; a < nrrd.dim; ++a) {
    const auto size = static_cast<std::int64_t>(nrrd.axis[a].size);
    if (size < 1) refuse(path, fmt::format("axis {} has size {}", a, size));
    if (__builtin_mul_overflow(product, size, &product)) {
      refuse(path, "the product of the sizes overflows 64-bit integers");
    }
    info.sizes.push_back(size);
  }
  result.layout = find_axis_layout(path, nrrd);
  if (product > limits.max_voxels) {
    refuse(path, fmt::format("{} voxels exceed the memory cap of {} voxels", product,
                             limits.max_voxels));
  }
  info.layer_count = result.layout.layer_count;
  info.geometry = find_geometry(path, nrrd, result.layout, info.frame_source);
  info.space = space_name(nrrd.space);
  info.is_slicer_segmentation = has_segment_fields(nrrd);
  return result;
}

// teem 1.12 formats its error messages with vsprintf into 1,025-byte buffers (biffAddf): a
// malformed header line, or a file name, longer than that aborts the process ("buffer overflow
// detected") instead of returning an error. Such files are refused here before teem reads them.
// Key/value lines (key:=value, which Slicer writes long) and comments are not quoted by teem.
constexpr std::size_t kLongestQuotableLine = 800;

// A detached header names the files teem opens for the voxels, and teem opens them while it reads
// the header (even when told to skip the data). A user's header can name anything: a FIFO or
// /dev/stdin blocks the stage for ever, /dev/urandom never ends, a printf pattern expands (with
// the header's own numbers) to millions of names. So the "data file" field is checked before teem
// sees the file: only regular files, named one by one, at most kMaxDataFiles of them.
constexpr std::size_t kMaxDataFiles = 4096;

std::string trimmed(const std::string& text) {
  const auto first = text.find_first_not_of(" \t");
  if (first == std::string::npos) return "";
  return text.substr(first, text.find_last_not_of(" \t") - first + 1);
}

// The value of a "data file:" (or "datafile:") header line, or nullopt for other lines.
std::optional<std::string> data_file_value(const std::string& line) {
  const auto colon = line.find(':');
  if (colon == std::string::npos) return std::nullopt;
  std::string key = line.substr(0, colon);
  std::transform(key.begin(), key.end(), key.begin(), [](unsigned char c) { return std::tolower(c); });
  if (key != "data file" && key != "datafile") return std::nullopt;
  return trimmed(line.substr(colon + 1));
}

void refuse_unsafe_data_file(const fs::path& path, const std::string& name) {
  fs::path data = name;
  if (data.is_relative()) data = path.parent_path() / data;  // teem's header-relative rule
  std::error_code ec;
  if (!fs::exists(data, ec)) refuse(path, fmt::format("its data file {} does not exist", data.string()));
  if (!fs::is_regular_file(data, ec)) {
    refuse(path, fmt::format("its data file {} is not a regular file (a device, FIFO or folder): "
                             "voxel data must come from a file",
                             data.string()));
  }
}

void refuse_what_teem_cannot_report(const fs::path& path) {
  if (path.string().size() > kLongestQuotableLine) {
    refuse(path, fmt::format("the path is {} characters long; teem reads paths up to {} characters "
                             "(move or link the file to a shorter path)",
                             path.string().size(), kLongestQuotableLine));
  }
  std::ifstream in(path, std::ios::binary);
  char magic[7] = {};
  in.read(magic, sizeof(magic));
  if (in.gcount() < 7 || std::string(magic, 7) != "NRRD000") {
    refuse(path, "is not a NRRD file: it does not start with the magic line NRRD000N");
  }
  in.seekg(0);
  std::string line;
  int line_number = 0;
  constexpr std::size_t kHeaderScanLimit = std::size_t{64} << 20;
  std::size_t scanned = 0;
  bool header_ended = false;        // a blank line ends the header (the voxels follow)
  bool names_data_file = false;     // a detached header: the voxels are elsewhere
  bool listing_data_files = false;  // after "data file: LIST" every line names one
  std::size_t data_files = 0;
  const auto check_line = [&](const std::string& piece) {
    if (piece.empty()) return;
    if (listing_data_files) {
      if (++data_files > kMaxDataFiles) {
        refuse(path, fmt::format("its header lists more than {} data files", kMaxDataFiles));
      }
      refuse_unsafe_data_file(path, trimmed(piece));
      return;
    }
    if (piece[0] == '#' || piece.find(":=") != std::string::npos) return;
    if (const auto value = data_file_value(piece)) {
      names_data_file = true;
      std::istringstream tokens(*value);
      std::string first;
      tokens >> first;
      if (first == "LIST") {
        listing_data_files = true;
      } else if (value->find('%') != std::string::npos || std::distance(std::istream_iterator<std::string>(tokens),
                                                                         std::istream_iterator<std::string>()) >= 2) {
        refuse(path, fmt::format("its \"data file\" field is a file-name pattern (\"{}\"): list the data "
                                 "files one by one (data file: LIST) or keep the voxels in the header's file",
                                 *value));
      } else {
        refuse_unsafe_data_file(path, *value);
      }
    }
    if (piece.size() > kLongestQuotableLine) {
      refuse(path, fmt::format("header line {} is {} characters long and is not a key:=value line: "
                               "a malformed header",
                               line_number, piece.size()));
    }
  };
  while (std::getline(in, line) && scanned < kHeaderScanLimit) {
    ++line_number;
    scanned += line.size() + 1;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) {  // the blank line that ends the header
      header_ended = true;
      break;
    }
    // A header is text. teem reads a line with a NUL byte as a C string but keeps the rest of its
    // line buffer, and quoted such a line (over 1,000 bytes of an earlier line behind the NUL) in
    // an error message: the overflow above. Control bytes other than tab and carriage return are
    // refused before teem sees them.
    const auto binary = std::find_if(line.begin(), line.end(), [](char c) {
      const auto byte = static_cast<unsigned char>(c);
      return (byte < 0x20 && byte != '\t' && byte != '\r') || byte == 0x7f;
    });
    if (binary != line.end()) {
      refuse(path, fmt::format("header line {} holds a binary byte (0x{:02x} at column {}): a damaged header, "
                               "or voxel data where the header should be",
                               line_number, static_cast<unsigned char>(*binary), binary - line.begin() + 1));
    }
    // teem also ends a line at a carriage return; every piece is checked as a line of its own.
    std::istringstream pieces(line);
    for (std::string piece; std::getline(pieces, piece, '\r');) check_line(piece);
  }
  // Refused here rather than by teem, whose error path for it leaks (LeakSanitizer, fuzz_nrrd).
  if (!header_ended && !names_data_file && scanned < kHeaderScanLimit) {
    refuse(path, "the header ends without voxel data (a truncated file, or a detached header "
                 "without its \"data file\" field)");
  }
}

struct LoadedNrrd {
  NrrdPtr nrrd;
  Inspection inspection;
};

// A file named in a detached header, as teem resolves it: relative to the header's folder.
fs::path teem_data_file(const NrrdIoState& io, const char* name) {
  const fs::path data = name;
  return data.is_absolute() || io.path == nullptr ? data : fs::path(io.path) / data;
}

// The voxels of a gzip or bzip2 payload, decoded here rather than by teem (whose readers leak
// on damaged data and skip the final checksum, see compressed_payload.hpp) as teem lays them
// out: one stream per data file, each after "line skip" lines, "byte skip" counted in decoded
// bytes, then the byte order fixed. `single_payload` is the data file teem kept open after the
// header (when there is one).
void read_compressed_voxels(const fs::path& path, Nrrd& nrrd, NrrdIoState& io, std::FILE* single_payload) {
  const bool bzip2 = io.encoding == nrrdEncodingBzip2;
  if (io.byteSkip < 0) {
    refuse(path, fmt::format("\"byte skip: -1\" (the voxels end the file) applies to raw data only; "
                             "a {} payload must give the number of decoded bytes to skip",
                             bzip2 ? "bzip2" : "gzip"));
  }
  std::array<size_t, NRRD_DIM_MAX> sizes{};
  for (unsigned a = 0; a < nrrd.dim; ++a) sizes[a] = nrrd.axis[a].size;
  if (nrrdMaybeAlloc_nva(&nrrd, nrrd.type, nrrd.dim, sizes.data()) != 0) {
    refuse(path, fmt::format("cannot allocate memory for the voxels: {}", teem_error()));
  }
  const unsigned files = std::max(io.dataFNArr->len, 1u);
  const std::size_t piece_bytes = nrrdElementNumber(&nrrd) / files * nrrdElementSize(&nrrd);
  for (unsigned f = 0; f < files; ++f) {
    FilePtr opened;
    std::FILE* file = single_payload;
    std::string where;
    if (files > 1) {
      const fs::path data = teem_data_file(io, io.dataFN[f]);
      where = fmt::format(" (data file {}, {} of {})", data.string(), f + 1, files);
      opened.reset(std::fopen(data.c_str(), "rb"));
      if (!opened) refuse(path, fmt::format("cannot open the voxel data{}: {}", where, std::strerror(errno)));
      if (nrrdLineSkip(opened.get(), &io) != 0) {
        refuse(path, fmt::format("cannot read the voxel data{}: {}", where, teem_error()));
      }
      file = opened.get();
    }
    PROSTASIM_CHECK(file != nullptr, pipeline::InternalError, "teem kept no data file open for " + path.string());
    char* out = static_cast<char*>(nrrd.data) + f * piece_bytes;
    const auto compression = bzip2 ? segmentation::Compression::Bzip2 : segmentation::Compression::Gzip;
    if (const auto problem = segmentation::read_compressed_stream(compression, file, io.byteSkip, out, piece_bytes)) {
      refuse(path, fmt::format("cannot read the voxel data{} (the file is truncated or its data are "
                               "corrupt): {}",
                               where, *problem));
    }
  }
  if (io.endian != airEndianUnknown && nrrdElementSize(&nrrd) > 1 && io.endian != airMyEndian()) {
    nrrdSwapEndian(&nrrd);
  }
}

LoadedNrrd load(const fs::path& path, bool header_only, const NrrdReadLimits& limits) {
  std::error_code ec;
  if (!fs::exists(path, ec)) refuse(path, "file not found");
  if (!fs::is_regular_file(path, ec)) refuse(path, "is not a regular file");
  refuse_what_teem_cannot_report(path);
  static const bool quiet = [] {
    nrrdStateVerboseIO = 0;  // teem prints progress on stderr otherwise
    return true;
  }();
  (void)quiet;
  NrrdIoStatePtr io(nrrdIoStateNew());
  PROSTASIM_CHECK(io != nullptr, pipeline::InternalError, "teem cannot allocate its I/O state");
  // Header first: the sizes are checked against the memory cap before teem allocates anything.
  // teem keeps a single data file open, at the first byte of the payload (after any "line
  // skip"), for the compressed payloads read below without teem; this function closes it.
  nrrdIoStateSet(io.get(), nrrdIoStateSkipData, AIR_TRUE);
  nrrdIoStateSet(io.get(), nrrdIoStateKeepNrrdDataFileOpen, AIR_TRUE);
  NrrdPtr header(nrrdNew());
  PROSTASIM_CHECK(header != nullptr, pipeline::InternalError, "teem cannot allocate a nrrd");
  const int header_failed = nrrdLoad(header.get(), path.c_str(), io.get());
  // On failure nrrdLoad closes the header file, which is the kept data file of attached voxels.
  const bool attached = io->dataFNArr == nullptr || io->dataFNArr->len == 0;
  const FilePtr payload(header_failed != 0 && attached ? nullptr : io->dataFile);
  io->dataFile = nullptr;
  if (header_failed != 0) {
    const std::string problem = teem_error();
    if (problem.find("no \"data file\" given") != std::string::npos) {
      refuse(path, "the header ends without voxel data (a truncated file, or a detached header "
                   "without its \"data file\" field)");
    }
    refuse(path, fmt::format("not a readable NRRD file: {}", problem));
  }
  if (io->format != nrrdFormatNRRD) {
    refuse(path, fmt::format("is not a NRRD file (teem reads it as {}); label maps in NRRD start "
                             "with the magic line NRRD000N",
                             io->format != nullptr ? io->format->name : "an unknown format"));
  }
  LoadedNrrd loaded;
  loaded.inspection = inspect(path, *header, *io, limits);
  if (header_only) {
    loaded.nrrd = std::move(header);
    return loaded;
  }
  if (io->encoding == nrrdEncodingBzip2 || io->encoding == nrrdEncodingGzip) {
    read_compressed_voxels(path, *header, *io, payload.get());
    loaded.nrrd = std::move(header);
    return loaded;
  }
  NrrdIoStatePtr data_io(nrrdIoStateNew());
  PROSTASIM_CHECK(data_io != nullptr, pipeline::InternalError, "teem cannot allocate its I/O state");
  loaded.nrrd.reset(nrrdNew());
  PROSTASIM_CHECK(loaded.nrrd != nullptr, pipeline::InternalError, "teem cannot allocate a nrrd");
  if (nrrdLoad(loaded.nrrd.get(), path.c_str(), data_io.get()) != 0) {
    refuse(path, fmt::format("cannot read the voxel data (the file is truncated or its data are "
                             "corrupt): {}",
                             teem_error()));
  }
  if (loaded.nrrd->data == nullptr) refuse(path, "teem read no voxel data");
  // The same file read twice: the second header must agree with the first (it was just checked).
  loaded.inspection = inspect(path, *loaded.nrrd, *data_io, limits);
  return loaded;
}

// Calls visit(T{}) with the C type of a teem voxel type.
template <typename Visitor>
void dispatch_type(const fs::path& path, int type, Visitor&& visit) {
  switch (type) {
    case nrrdTypeChar: visit(std::int8_t{}); return;
    case nrrdTypeUChar: visit(std::uint8_t{}); return;
    case nrrdTypeShort: visit(std::int16_t{}); return;
    case nrrdTypeUShort: visit(std::uint16_t{}); return;
    case nrrdTypeInt: visit(std::int32_t{}); return;
    case nrrdTypeUInt: visit(std::uint32_t{}); return;
    case nrrdTypeLLong: visit(std::int64_t{}); return;
    case nrrdTypeULLong: visit(std::uint64_t{}); return;
    case nrrdTypeFloat: visit(float{}); return;
    case nrrdTypeDouble: visit(double{}); return;
    default: break;
  }
  refuse(path, fmt::format("unsupported voxel type {}", type));
}

// Every element as an int32 label, refusing NaN, fractions and values beyond 32 bits.
std::vector<std::int32_t> element_labels(const fs::path& path, const Nrrd& nrrd) {
  const std::size_t n = nrrdElementNumber(&nrrd);
  std::vector<std::int32_t> out(n);
  dispatch_type(path, nrrd.type, [&](auto tag) {
    using Stored = decltype(tag);
    const auto* data = static_cast<const Stored*>(nrrd.data);
    for (std::size_t e = 0; e < n; ++e) {
      const Stored value = data[e];
      if constexpr (std::is_floating_point_v<Stored>) {
        if (std::isnan(value)) refuse(path, fmt::format("NaN at element {} in a label map", e));
        if (!std::isfinite(value) || value != std::round(value)) {
          refuse(path, fmt::format("non-integer value {} at element {}: not a label map",
                                   static_cast<double>(value), e));
        }
        if (value < std::numeric_limits<std::int32_t>::min() ||
            value > std::numeric_limits<std::int32_t>::max()) {
          refuse(path, fmt::format("label value {} at element {} does not fit in 32 bits",
                                   static_cast<double>(value), e));
        }
      } else if constexpr (sizeof(Stored) >= 4) {
        if ((std::is_signed_v<Stored> &&
             static_cast<std::int64_t>(value) < std::numeric_limits<std::int32_t>::min()) ||
            static_cast<std::uint64_t>(std::max<Stored>(value, 0)) >
                static_cast<std::uint64_t>(std::numeric_limits<std::int32_t>::max())) {
          refuse(path, fmt::format("label value {} at element {} does not fit in 32 bits",
                                   static_cast<long double>(value), e));
        }
      }
      out[e] = static_cast<std::int32_t>(value);
    }
  });
  return out;
}

// Voxel (i, j, k) of layer l, as an element index of the loaded array.
std::int64_t element_index(const AxisLayout& layout, std::int64_t i, std::int64_t j,
                           std::int64_t k, std::int64_t layer) {
  return i * layout.spatial_stride[0] + j * layout.spatial_stride[1] +
         k * layout.spatial_stride[2] + layer * layout.layer_stride;
}

std::string key_value(const Nrrd& nrrd, const std::string& key) {
  char* value = nrrdKeyValueGet(&nrrd, key.c_str());
  std::string out = value ? value : "";
  std::free(value);
  return out;
}

int parse_segment_int(const fs::path& path, const std::string& key, const std::string& text) {
  std::size_t used = 0;
  long value = 0;
  try {
    value = std::stol(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  while (used < text.size() && std::isspace(static_cast<unsigned char>(text[used]))) ++used;
  if (text.empty() || used != text.size() || value < 0 || value > 1'000'000) {
    refuse(path, fmt::format("{}:=\"{}\" is not a non-negative integer", key, text));
  }
  return static_cast<int>(value);
}

std::vector<SlicerSegment> parse_segments(const fs::path& path, const Nrrd& nrrd,
                                          std::int64_t layer_count) {
  // Segment indices present, from every "Segment<N>_<field>" key.
  const std::regex& segment_key = segment_key_pattern();
  std::map<int, bool> indices;
  const unsigned n = nrrdKeyValueSize(&nrrd);
  bool any_layer_field = false;
  for (unsigned k = 0; k < n; ++k) {
    char* key = nullptr;
    char* value = nullptr;
    nrrdKeyValueIndex(&nrrd, &key, &value, k);
    std::smatch match;
    const std::string name = key ? key : "";
    std::free(key);
    std::free(value);
    if (std::regex_match(name, match, segment_key)) {
      const std::string digits = match[1].str();
      if (digits.size() > 6) refuse(path, fmt::format("segment index in {} is too large", name));
      indices[std::stoi(digits)] = true;
      if (name.size() > 6 && name.compare(name.size() - 6, 6, "_Layer") == 0) any_layer_field = true;
    }
  }
  if (indices.empty()) {
    refuse(path, "has no Segment<N>_ fields: not a 3D Slicer segmentation (read it as a plain "
                 "label map, or save it from Slicer's Segment Editor)");
  }
  std::vector<SlicerSegment> segments;
  std::map<std::pair<int, int>, int> owner;  // (layer, label value) -> segment index
  for (const auto& [index, unused] : indices) {
    (void)unused;
    SlicerSegment segment;
    segment.index = index;
    const std::string prefix = fmt::format("Segment{}_", index);
    segment.id = key_value(nrrd, prefix + "ID");
    segment.name = key_value(nrrd, prefix + "Name");
    if (segment.name.empty()) segment.name = segment.id.empty() ? prefix.substr(0, prefix.size() - 1) : segment.id;
    const std::string layer = key_value(nrrd, prefix + "Layer");
    const std::string label = key_value(nrrd, prefix + "LabelValue");
    // Files from before shared layers keep one binary layer per segment and no Layer field.
    segment.layer = !layer.empty() ? parse_segment_int(path, prefix + "Layer", layer)
                    : (any_layer_field || layer_count == 1) ? 0
                                                            : index;
    segment.label_value = label.empty() ? 1 : parse_segment_int(path, prefix + "LabelValue", label);
    if (segment.layer >= layer_count) {
      refuse(path, fmt::format("segment {} (\"{}\") is in layer {}, but the file has {} layer{}",
                               index, segment.name, segment.layer, layer_count,
                               layer_count == 1 ? "" : "s"));
    }
    if (segment.label_value == 0) {
      refuse(path, fmt::format("segment {} (\"{}\") has label value 0, which is the background",
                               index, segment.name));
    }
    const auto [it, inserted] = owner.emplace(std::make_pair(segment.layer, segment.label_value), index);
    if (!inserted) {
      refuse(path, fmt::format("segments {} and {} both claim label value {} in layer {}",
                               it->second, index, segment.label_value, segment.layer));
    }
    std::stringstream color(key_value(nrrd, prefix + "Color"));
    std::array<double, 3> rgb{};
    if (color >> rgb[0] >> rgb[1] >> rgb[2]) {
      for (double& c : rgb) c = std::clamp(c, 0.0, 1.0);
      segment.color = rgb;
    }
    segment.flattened_label = static_cast<int>(segments.size()) + 1;
    segments.push_back(std::move(segment));
  }
  return segments;
}

}  // namespace

NrrdHeaderInfo read_nrrd_header(const fs::path& path, const NrrdReadLimits& limits) {
  return load(path, true, limits).inspection.info;
}

LabelImage read_nrrd_label_image(const fs::path& path, const NrrdReadLimits& limits) {
  const LoadedNrrd loaded = load(path, false, limits);
  const AxisLayout& layout = loaded.inspection.layout;
  if (layout.layer_count > 1) {
    refuse(path, fmt::format("is 4-D with {} layers; a plain label map is one 3-D volume (a 3D "
                             "Slicer segmentation with layers needs its Segment<N>_ fields)",
                             layout.layer_count));
  }
  const std::vector<std::int32_t> elements = element_labels(path, *loaded.nrrd);
  LabelImage image;
  image.geometry = loaded.inspection.info.geometry;
  const auto& d = image.geometry.dims;
  image.voxels.resize(static_cast<std::size_t>(image.geometry.voxel_count()));
  for (std::int64_t k = 0; k < d[2]; ++k)
    for (std::int64_t j = 0; j < d[1]; ++j)
      for (std::int64_t i = 0; i < d[0]; ++i)
        image.voxels[image.geometry.index(i, j, k)] = elements[element_index(layout, i, j, k, 0)];
  return image;
}

std::vector<SlicerSegment> read_slicer_segment_list(const fs::path& path,
                                                    const NrrdReadLimits& limits) {
  const LoadedNrrd loaded = load(path, true, limits);
  return parse_segments(path, *loaded.nrrd, loaded.inspection.layout.layer_count);
}

SlicerSegmentation read_slicer_segmentation(const fs::path& path, const NrrdReadLimits& limits) {
  LoadedNrrd loaded = load(path, false, limits);
  const AxisLayout& layout = loaded.inspection.layout;
  SlicerSegmentation result;
  result.header = loaded.inspection.info;
  result.segments = parse_segments(path, *loaded.nrrd, layout.layer_count);
  const std::vector<std::int32_t> elements = element_labels(path, *loaded.nrrd);
  loaded.nrrd.reset();  // the copy above is all that is needed from here on

  // Per layer, label value -> position in `segments` (dense: label values are small).
  int max_value = 0;
  for (const SlicerSegment& s : result.segments) max_value = std::max(max_value, s.label_value);
  std::vector<std::vector<int>> segment_of(static_cast<std::size_t>(layout.layer_count),
                                           std::vector<int>(static_cast<std::size_t>(max_value) + 1, -1));
  for (std::size_t s = 0; s < result.segments.size(); ++s) {
    segment_of[result.segments[s].layer][result.segments[s].label_value] = static_cast<int>(s);
  }

  LabelImage& image = result.labels;
  image.geometry = result.header.geometry;
  const auto& d = image.geometry.dims;
  image.voxels.assign(static_cast<std::size_t>(image.geometry.voxel_count()), 0);
  std::map<std::pair<std::int64_t, std::int32_t>, std::int64_t> unclaimed;  // (layer, value) -> voxels
  for (std::int64_t k = 0; k < d[2]; ++k) {
    for (std::int64_t j = 0; j < d[1]; ++j) {
      for (std::int64_t i = 0; i < d[0]; ++i) {
        int winner = -1;
        int members = 0;
        for (std::int64_t layer = 0; layer < layout.layer_count; ++layer) {
          const std::int32_t value = elements[element_index(layout, i, j, k, layer)];
          if (value == 0) continue;
          const int s = value > 0 && value <= max_value ? segment_of[layer][value] : -1;
          if (s < 0) {
            ++unclaimed[{layer, value}];
            continue;
          }
          ++members;
          ++result.segments[s].voxel_count;
          if (winner >= 0) {
            // The later segment wins; the earlier one loses this voxel.
            const int loser = std::min(winner, s);
            ++result.segments[loser].voxels_overridden;
            winner = std::max(winner, s);
          } else {
            winner = s;
          }
        }
        if (members > 1) ++result.overlap_voxel_count;
        if (winner >= 0) {
          image.voxels[image.geometry.index(i, j, k)] = result.segments[winner].flattened_label;
        }
      }
    }
  }
  if (!unclaimed.empty()) {
    std::string list;
    for (const auto& [key, count] : unclaimed) {
      if (list.size() > 200) {
        list += ", ...";
        break;
      }
      list += fmt::format("{}value {} in layer {} ({} voxels)", list.empty() ? "" : ", ", key.second,
                          key.first, count);
    }
    refuse(path, fmt::format("voxels hold label values that no Segment<N>_LabelValue / _Layer "
                             "names: {}; the header does not match the voxels",
                             list));
  }
  return result;
}

}  // namespace prostasim::segmentation
