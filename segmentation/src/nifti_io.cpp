#include "prostasim/segmentation/nifti_io.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <type_traits>

#include <fmt/format.h>
#include <nifti2_io.h>

#include "captured_stderr.hpp"
#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::segmentation {
namespace fs = std::filesystem;

namespace {

constexpr std::int64_t nifti1_header_bytes = 348;
constexpr std::int64_t nifti2_header_bytes = 540;
// zlib's deflate expands at most 1032-fold (zlib FAQ): a .gz of N bytes holds at most ~1032 N.
constexpr std::int64_t deflate_max_ratio = 1032;

struct NiftiImageDeleter {
  void operator()(nifti_image* image) const { nifti_image_free(image); }
};
using NiftiImagePtr = std::unique_ptr<nifti_image, NiftiImageDeleter>;

// nifticlib prints its own "** ERROR" lines whatever the debug level; every call into it runs
// under a CapturedStderr so our InputError says what it said, once, naming the file.
void quiet_nifticlib() {
  static const bool once = [] {
    nifti_set_debug_level(0);
    return true;
  }();
  (void)once;
}

[[noreturn]] void refuse(const fs::path& path, const std::string& problem) {
  throw pipeline::InputError(fmt::format("{}: {}", path.string(), problem));
}

std::string nifticlib_said(detail::CapturedStderr& captured) {
  const std::string text = captured.text();
  return text.empty() ? "" : fmt::format(" (nifticlib: {})", text);
}

bool has_gzip_extension(const fs::path& path) {
  const std::string name = path.filename().string();
  return name.size() > 3 && name.compare(name.size() - 3, 3, ".gz") == 0;
}

// What we check before nifticlib sees the file, in nifticlib's own reading of the header.
struct RawHeader {
  int version = 0;
  std::array<std::int64_t, 8> dim{};
  int datatype = 0;
  int intent_code = 0;
  double vox_offset = 0.0;
  bool single_file = true;  // "n+1" / "n+2" (voxels after the header) rather than a .hdr/.img pair
};

std::uint32_t byte_swapped(std::uint32_t v) { return __builtin_bswap32(v); }

// The header bytes as stored (up to a NIfTI-2 header), read through znzlib so .gz works too.
std::string read_header_bytes(const fs::path& path, bool compressed) {
  detail::CapturedStderr captured;
  znzFile file = znzopen(path.c_str(), "rb", compressed ? 1 : 0);
  if (znz_isnull(file)) refuse(path, "cannot open the file" + nifticlib_said(captured));
  std::string bytes(static_cast<std::size_t>(nifti2_header_bytes), '\0');
  std::size_t got = 0;
  while (got < bytes.size()) {
    // znzread passes on gzread's -1 for a damaged stream as a huge size_t.
    const std::size_t n = znzread(&bytes[got], 1, bytes.size() - got, file);
    if (n == 0 || n > bytes.size() - got) break;
    got += n;
  }
  znzclose(file);
  bytes.resize(got);
  return bytes;
}

RawHeader read_raw_header(const fs::path& path) {
  quiet_nifticlib();
  std::error_code ec;
  if (!fs::exists(path, ec)) refuse(path, "file not found");
  if (fs::is_directory(path, ec)) refuse(path, "is a folder, not a NIfTI file");
  const bool compressed = has_gzip_extension(path);
  const std::string bytes = read_header_bytes(path, compressed);
  const std::string where = compressed ? " (after decompression)" : "";
  if (bytes.size() < 4) {
    refuse(path, fmt::format("truncated or not NIfTI: {} bytes{}, shorter than a NIfTI-1 header "
                             "({} bytes)",
                             bytes.size(), where, nifti1_header_bytes));
  }
  std::uint32_t stored_size = 0;
  std::memcpy(&stored_size, bytes.data(), 4);
  // nifticlib tells NIfTI-1 from NIfTI-2 by sizeof_hdr in either byte order.
  int version = 0;
  bool size_swapped = false;
  for (const auto& [bytes_of_version, v] :
       {std::pair<std::int64_t, int>{nifti1_header_bytes, 1}, {nifti2_header_bytes, 2}}) {
    if (stored_size == bytes_of_version) version = v;
    if (byte_swapped(stored_size) == bytes_of_version) {
      version = v;
      size_swapped = true;
    }
  }
  if (version == 0) {
    refuse(path, fmt::format("not a NIfTI-1/NIfTI-2 file: its header size field is {} (NIfTI-1 "
                             "has 348, NIfTI-2 540)",
                             static_cast<std::int32_t>(stored_size)));
  }
  const std::int64_t needed = version == 2 ? nifti2_header_bytes : nifti1_header_bytes;
  if (static_cast<std::int64_t>(bytes.size()) < needed) {
    refuse(path, fmt::format("truncated: a NIfTI-{} header is {} bytes, the file has only {}{}",
                             version, needed, bytes.size(), where));
  }
  // Byte order. nifticlib 3.0.1 decides it from dim[0] for NIfTI-1 but from sizeof_hdr for
  // NIfTI-2, and trusts the result (a crafted NIfTI-2 header with the other order in dim[0] makes
  // it write past a stack array). A genuine header has both in one order: a header whose two
  // disagree is refused, so every reading of it is the one checked here.
  std::string header_copy = bytes.substr(0, static_cast<std::size_t>(needed));
  void* header = header_copy.data();
  auto dim0_of = [&]() -> std::int64_t {
    if (version == 2) return static_cast<const nifti_2_header*>(header)->dim[0];
    return static_cast<const nifti_1_header*>(header)->dim[0];
  };
  auto plausible_dim0 = [](std::int64_t d) { return d >= 1 && d <= 7; };
  const std::int64_t stored_dim0 = dim0_of();
  const std::int64_t swapped_dim0 =
      version == 2 ? static_cast<std::int64_t>(__builtin_bswap64(static_cast<std::uint64_t>(stored_dim0)))
                   : static_cast<std::int16_t>(__builtin_bswap16(static_cast<std::uint16_t>(stored_dim0)));
  if (size_swapped) swap_nifti_header(header, version);
  if (!plausible_dim0(dim0_of())) {
    if (plausible_dim0(size_swapped ? stored_dim0 : swapped_dim0)) {
      refuse(path, fmt::format("damaged header: its byte order is inconsistent (sizeof_hdr is "
                               "stored {}, dim[0] in the other order)",
                               size_swapped ? "byte-swapped" : "in this machine's order"));
    }
    refuse(path, fmt::format("dim[0] = {} is not in 1..7", dim0_of()));
  }
  RawHeader raw;
  raw.version = version;
  auto magic_is = [&](const char* magic) {
    const char* stored = version == 2 ? static_cast<const nifti_2_header*>(header)->magic
                                      : static_cast<const nifti_1_header*>(header)->magic;
    return std::strncmp(stored, magic, 4) == 0;
  };
  const bool single = version == 2 ? magic_is("n+2") : magic_is("n+1");
  const bool pair = version == 2 ? magic_is("ni2") : magic_is("ni1");
  if (!single && !pair) {
    refuse(path, version == 1 ? "not a NIfTI-1/NIfTI-2 file (no NIfTI magic: ANALYZE 7.5 or "
                                "another format, without a world frame)"
                              : "not a NIfTI-2 file (its header size says NIfTI-2 but the magic "
                                "is not \"n+2\" or \"ni2\")");
  }
  raw.single_file = single;
  if (version == 1) {
    const auto* h = static_cast<const nifti_1_header*>(header);
    for (int d = 0; d < 8; ++d) raw.dim[d] = h->dim[d];
    raw.datatype = h->datatype;
    raw.intent_code = h->intent_code;
    raw.vox_offset = h->vox_offset;
  } else {
    const auto* h = static_cast<const nifti_2_header*>(header);
    for (int d = 0; d < 8; ++d) raw.dim[d] = h->dim[d];
    raw.datatype = h->datatype;
    raw.intent_code = h->intent_code;
    raw.vox_offset = static_cast<double>(h->vox_offset);
  }
  // nifticlib turns vox_offset into an integer byte offset: a NaN or huge one is not a file.
  if (!(std::isfinite(raw.vox_offset) && raw.vox_offset >= 0.0 && raw.vox_offset < 0x1p50)) {
    refuse(path, fmt::format("vox_offset = {} is not a byte offset in a file", raw.vox_offset));
  }
  return raw;
}

bool is_cifti_intent(int intent_code) {
  // NIFTI_INTENT_CONNECTIVITY_* (CIFTI-2) occupy 3000..3099.
  return intent_code >= 3000 && intent_code < 3100;
}

std::int64_t checked_voxel_product(const fs::path& path, const RawHeader& raw) {
  const int ndim = static_cast<int>(raw.dim[0]);
  if (ndim < 1 || ndim > 7) refuse(path, fmt::format("dim[0] = {} is not in 1..7", raw.dim[0]));
  std::int64_t product = 1;
  for (int d = 1; d <= ndim; ++d) {
    if (raw.dim[d] < 1) refuse(path, fmt::format("dim[{}] = {} is not positive", d, raw.dim[d]));
    if (__builtin_mul_overflow(product, raw.dim[d], &product)) {
      refuse(path, "the product of the dimensions overflows 64-bit integers");
    }
  }
  return product;
}

void validate_dimensions(const fs::path& path, const RawHeader& raw,
                         const NiftiReadLimits& limits) {
  if (is_cifti_intent(raw.intent_code)) {
    refuse(path, fmt::format("is a CIFTI file (intent code {}), not a 3-D volume", raw.intent_code));
  }
  const std::int64_t product = checked_voxel_product(path, raw);
  const int ndim = static_cast<int>(raw.dim[0]);
  for (int d = 5; d <= ndim; ++d) {
    if (raw.dim[d] > 1) {
      refuse(path, fmt::format("has {} dimensions (dim[{}] = {}); only 3-D volumes (or 4-D with "
                               "one volume) are accepted",
                               ndim, d, raw.dim[d]));
    }
  }
  if (product > limits.max_voxels) {
    refuse(path, fmt::format("{} voxels exceed the memory cap of {} voxels", product,
                             limits.max_voxels));
  }
}

Eigen::Matrix4d to_eigen(const nifti_dmat44& m) {
  Eigen::Matrix4d out;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) out(r, c) = m.m[r][c];
  return out;
}

nifti_dmat44 to_nifti(const Eigen::Matrix4d& m) {
  nifti_dmat44 out;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) out.m[r][c] = m(r, c);
  return out;
}

double millimetres_per_unit(int xyz_units) {
  switch (xyz_units) {
    case NIFTI_UNITS_METER: return 1000.0;
    case NIFTI_UNITS_MICRON: return 0.001;
    default: return 1.0;  // mm, or unknown (which every tool reads as mm)
  }
}

// A voxel edge outside 1 µm .. 1 m, or a voxel corner beyond 100 m from the origin, is no scan
// of a body: it is a damaged or crafted header (such a frame gives infinite volumes downstream).
constexpr double min_voxel_size_mm = 1e-3;
constexpr double max_voxel_size_mm = 1e3;
constexpr double max_world_coordinate_mm = 1e5;

void check_plausible_frame(const fs::path& path, const ImageGeometry& geometry,
                           const std::string& source) {
  for (int a = 0; a < 3; ++a) {
    const double size = geometry.spacing_mm[a];
    if (!(size >= min_voxel_size_mm && size <= max_voxel_size_mm)) {
      refuse(path, fmt::format("the {} gives a voxel size of {:g} mm along axis {}, outside "
                               "{:g}..{:g} mm: a damaged header, not a scan",
                               source, size, a + 1, min_voxel_size_mm, max_voxel_size_mm));
    }
  }
  for (int corner = 0; corner < 8; ++corner) {
    Eigen::Vector4d index(0, 0, 0, 1);
    for (int a = 0; a < 3; ++a)
      if (corner & (1 << a)) index[a] = static_cast<double>(geometry.dims[a]);
    const Eigen::Vector3d world = (geometry.voxel_to_world * index).head<3>();
    if (!(world.array().abs() <= max_world_coordinate_mm).all()) {
      refuse(path, fmt::format("the {} puts a corner of the image at ({:g}, {:g}, {:g}) mm, "
                               "beyond {:g} mm from the origin: a damaged header, not a scan",
                               source, world[0], world[1], world[2], max_world_coordinate_mm));
    }
  }
  if (!std::isfinite(geometry.voxel_volume_mm3()) || !(geometry.voxel_volume_mm3() > 0.0)) {
    refuse(path, fmt::format("the {} gives a voxel volume of {:g} mm^3", source,
                             geometry.voxel_volume_mm3()));
  }
}

ImageGeometry geometry_from(const fs::path& path, const nifti_image& nim,
                            const std::array<std::int64_t, 7>& dims, std::string& source) {
  ImageGeometry geometry;
  geometry.dims = {dims[0], dims[1], dims[2]};
  Eigen::Matrix4d affine = Eigen::Matrix4d::Identity();
  if (nim.sform_code > 0) {
    affine = to_eigen(nim.sto_xyz);
    source = "sform";
  } else if (nim.qform_code > 0) {
    affine = to_eigen(nim.qto_xyz);
    source = "qform";
  } else {
    const double spacing[3] = {nim.dx, nim.dy, nim.dz};
    for (int a = 0; a < 3; ++a) {
      if (!(std::isfinite(spacing[a]) && spacing[a] != 0.0)) {
        refuse(path, fmt::format("no sform or qform and pixdim[{}] = {} is not a voxel size", a + 1,
                                 spacing[a]));
      }
      affine(a, a) = std::abs(spacing[a]);
    }
    source = "pixdim";
  }
  const double scale = millimetres_per_unit(nim.xyz_units);
  affine.topRows<3>() *= scale;
  const Eigen::Matrix3d linear = affine.topLeftCorner<3, 3>();
  const double determinant = linear.determinant();
  if (!affine.allFinite() || !std::isfinite(determinant) || !(std::abs(determinant) > 0.0)) {
    refuse(path, fmt::format("the {} voxel-to-world matrix is singular or not finite", source));
  }
  geometry.voxel_to_world = affine;
  for (int a = 0; a < 3; ++a) geometry.spacing_mm[a] = linear.col(a).norm();
  check_plausible_frame(path, geometry, source);
  return geometry;
}

NiftiImagePtr open_validated(const fs::path& path, const NiftiReadLimits& limits,
                             NiftiHeaderInfo& info) {
  const RawHeader raw = read_raw_header(path);
  validate_dimensions(path, raw, limits);
  NiftiImagePtr nim;
  {
    detail::CapturedStderr captured;
    nim.reset(nifti_image_read(path.c_str(), 0));
    if (!nim) refuse(path, "nifticlib cannot read the header" + nifticlib_said(captured));
  }
  if (nifti_looks_like_cifti(nim.get())) refuse(path, "is a CIFTI file, not a 3-D volume");
  for (int e = 0; e < nim->num_ext; ++e) {
    if (nim->ext_list[e].ecode == NIFTI_ECODE_CIFTI) {
      refuse(path, "is a CIFTI file (CIFTI header extension), not a 3-D volume");
    }
  }
  info.version = raw.version == 2 ? NiftiVersion::nifti2 : NiftiVersion::nifti1;
  info.datatype = nim->datatype;
  const char* type_name = nifti_datatype_to_string(nim->datatype);
  info.datatype_name = type_name ? type_name : "unknown";
  if (info.datatype_name.rfind("NIFTI_TYPE_", 0) == 0) info.datatype_name.erase(0, 11);
  info.ndim = static_cast<int>(raw.dim[0]);
  // The standard ignores dim[i] beyond dim[0] (nifticlib passes them on, even 0): they are 1.
  for (int d = 1; d <= 7; ++d) info.dims[d - 1] = d <= raw.dim[0] ? raw.dim[d] : 1;
  info.sform_code = nim->sform_code;
  info.qform_code = nim->qform_code;
  info.intent_code = nim->intent_code;
  info.geometry = geometry_from(path, *nim, info.dims, info.frame_source);
  return nim;
}

void require_single_volume(const fs::path& path, const NiftiHeaderInfo& info) {
  if (info.ndim < 3) {
    refuse(path, fmt::format("is a {}-D image (dim[0] = {}, {} x {}); a label map or image must "
                             "be a 3-D volume",
                             info.ndim, info.ndim, info.dims[0], info.dims[1]));
  }
  if (info.dims[3] > 1) {
    refuse(path, fmt::format("is 4-D with {} volumes; a label map or image must be one 3-D volume",
                             info.dims[3]));
  }
}

bool is_supported_datatype(int datatype) {
  switch (datatype) {
    case DT_INT8: case DT_UINT8: case DT_INT16: case DT_UINT16: case DT_INT32: case DT_UINT32:
    case DT_INT64: case DT_UINT64: case DT_FLOAT32: case DT_FLOAT64: return true;
    default: return false;
  }
}

void require_supported_datatype(const fs::path& path, int datatype) {
  if (is_supported_datatype(datatype)) return;
  const char* name = nifti_datatype_to_string(datatype);
  refuse(path, fmt::format("unsupported voxel datatype {} ({})", name ? name : "unknown", datatype));
}

// Before any voxel is allocated: the file must be able to hold what the header declares. A plain
// file is measured; a .gz of N bytes cannot expand beyond deflate's 1032-fold (so a 97-byte file
// declaring 512^3 voxels is refused at once instead of after gigabytes of allocation).
void require_file_can_hold_voxels(const fs::path& path, const nifti_image& nim) {
  if (nim.iname == nullptr) refuse(path, "nifticlib found no voxel data file");
  std::error_code ec;
  const auto size = static_cast<std::int64_t>(fs::file_size(nim.iname, ec));
  if (ec) refuse(path, fmt::format("cannot open the voxel data file {}", nim.iname));
  std::int64_t needed = 0;
  if (__builtin_mul_overflow(static_cast<std::int64_t>(nim.nvox),
                             static_cast<std::int64_t>(nim.nbyper), &needed) ||
      __builtin_add_overflow(needed, static_cast<std::int64_t>(nim.iname_offset), &needed)) {
    refuse(path, "the voxel data size overflows 64-bit integers");
  }
  if (!nifti_is_gzfile(nim.iname)) {
    if (size < needed) {
      refuse(path, fmt::format("truncated: {} bytes of header and voxels expected, {} found", needed,
                               size));
    }
    return;
  }
  constexpr std::int64_t gzip_framing_bytes = 64;
  if (size > (std::numeric_limits<std::int64_t>::max() - gzip_framing_bytes) / deflate_max_ratio)
    return;
  const std::int64_t most = deflate_max_ratio * size + gzip_framing_bytes;
  if (needed > most) {
    refuse(path, fmt::format("truncated: the header declares {} bytes of header and voxels, but a "
                             ".gz file of {} bytes holds at most {} (deflate expands at most "
                             "{}-fold)",
                             needed, size, most, deflate_max_ratio));
  }
}

// nifti_image_load (nifti_read_buffer) silently turns NaN and infinities in float data into 0, so a
// label map with NaN would pass as background. Float voxels are read as stored, through znzlib.
void load_float_voxels_as_stored(const fs::path& path, nifti_image& nim) {
  const std::size_t bytes = static_cast<std::size_t>(nim.nvox) * nim.nbyper;
  void* data = std::malloc(bytes);  // nifti_image_free releases it with free()
  if (data == nullptr) refuse(path, fmt::format("cannot allocate {} bytes", bytes));
  nim.data = data;
  detail::CapturedStderr captured;
  znzFile file = znzopen(nim.iname, "rb", nifti_is_gzfile(nim.iname));
  if (znz_isnull(file)) refuse(path, fmt::format("cannot open the voxel data file {}", nim.iname));
  std::size_t read = 0;
  // gzseek returns the new offset, fseek 0: both are non-negative on success.
  if (znzseek(file, static_cast<znz_off_t>(nim.iname_offset), SEEK_SET) >= 0) {
    while (read < bytes) {
      const std::size_t n = znzread(static_cast<char*>(data) + read, 1, bytes - read, file);
      if (n == 0 || n > bytes - read) break;  // gzread's -1 arrives as a huge size_t
      read += n;
    }
  }
  znzclose(file);
  if (read < bytes) {
    refuse(path, fmt::format("truncated: {} bytes of voxel data expected, {} read", bytes, read));
  }
  if (nim.swapsize > 1 && nim.byteorder != nifti_short_order()) {
    nifti_swap_Nbytes(nim.nvox, nim.swapsize, data);
  }
}

// Loads the voxels, refusing truncated data with the sizes involved.
void load_voxels(const fs::path& path, nifti_image& nim) {
  require_supported_datatype(path, nim.datatype);
  require_file_can_hold_voxels(path, nim);
  if (nim.datatype == DT_FLOAT32 || nim.datatype == DT_FLOAT64) {
    load_float_voxels_as_stored(path, nim);
    return;
  }
  detail::CapturedStderr captured;
  if (nifti_image_load(&nim) != 0 || nim.data == nullptr) {
    refuse(path, "truncated or unreadable voxel data" + nifticlib_said(captured));
  }
}

// value * slope + intercept when the header asks for scaling (as nibabel and ITK apply it).
struct Scaling {
  bool active = false;
  double slope = 1.0;
  double intercept = 0.0;
};

Scaling scaling_of(const nifti_image& nim) {
  Scaling s;
  if (std::isfinite(nim.scl_slope) && nim.scl_slope != 0.0 &&
      (nim.scl_slope != 1.0 || (std::isfinite(nim.scl_inter) && nim.scl_inter != 0.0))) {
    s.active = true;
    s.slope = nim.scl_slope;
    s.intercept = std::isfinite(nim.scl_inter) ? nim.scl_inter : 0.0;
  }
  return s;
}

template <typename Stored>
void convert_labels(const fs::path& path, const nifti_image& nim, const Scaling& scaling,
                    std::vector<std::int32_t>& out) {
  const auto* data = static_cast<const Stored*>(nim.data);
  const std::int64_t n = static_cast<std::int64_t>(out.size());
  constexpr double lo = std::numeric_limits<std::int32_t>::min();
  constexpr double hi = std::numeric_limits<std::int32_t>::max();
  for (std::int64_t v = 0; v < n; ++v) {
    if constexpr (std::is_integral_v<Stored> && sizeof(Stored) <= 2) {
      if (!scaling.active) {
        out[v] = static_cast<std::int32_t>(data[v]);
        continue;
      }
    }
    double value = static_cast<double>(data[v]);
    if constexpr (std::is_integral_v<Stored> && sizeof(Stored) == 8) {
      // int64/uint64 beyond int32 cannot be a label of ours; compare before the double cast.
      if (data[v] > static_cast<Stored>(std::numeric_limits<std::int32_t>::max()) ||
          (std::is_signed_v<Stored> &&
           static_cast<std::int64_t>(data[v]) < std::numeric_limits<std::int32_t>::min())) {
        refuse(path, fmt::format("label value {} at voxel {} does not fit in 32 bits",
                                 static_cast<long double>(data[v]), v));
      }
    }
    if (scaling.active) value = value * scaling.slope + scaling.intercept;
    if (std::isnan(value)) refuse(path, fmt::format("NaN at voxel {} in a label map", v));
    if (!std::isfinite(value) || value != std::round(value)) {
      refuse(path, fmt::format("non-integer value {} at voxel {}: not a label map", value, v));
    }
    if (value < lo || value > hi) {
      refuse(path, fmt::format("label value {} at voxel {} does not fit in 32 bits", value, v));
    }
    out[v] = static_cast<std::int32_t>(value);
  }
}

template <typename Stored>
void convert_intensities(const fs::path& path, const nifti_image& nim, const Scaling& scaling,
                         std::vector<float>& out) {
  const auto* data = static_cast<const Stored*>(nim.data);
  const std::int64_t n = static_cast<std::int64_t>(out.size());
  for (std::int64_t v = 0; v < n; ++v) {
    double value = static_cast<double>(data[v]);
    if (scaling.active) value = value * scaling.slope + scaling.intercept;
    if (!std::isfinite(value)) {
      refuse(path, fmt::format("non-finite intensity {} at voxel {}", value, v));
    }
    // Checked before the cast: a double beyond FLT_MAX would become an infinite float.
    if (std::abs(value) > static_cast<double>(std::numeric_limits<float>::max())) {
      refuse(path, fmt::format("intensity {:g} at voxel {} exceeds the float32 range (+/-{:g})",
                               value, v, static_cast<double>(std::numeric_limits<float>::max())));
    }
    out[v] = static_cast<float>(value);
  }
}

template <typename Visitor>
void dispatch_datatype(const fs::path& path, int datatype, bool allow_float, Visitor&& visit) {
  switch (datatype) {
    case DT_INT8: visit(std::int8_t{}); return;
    case DT_UINT8: visit(std::uint8_t{}); return;
    case DT_INT16: visit(std::int16_t{}); return;
    case DT_UINT16: visit(std::uint16_t{}); return;
    case DT_INT32: visit(std::int32_t{}); return;
    case DT_UINT32: visit(std::uint32_t{}); return;
    case DT_INT64: visit(std::int64_t{}); return;
    case DT_UINT64: visit(std::uint64_t{}); return;
    case DT_FLOAT32: if (allow_float) { visit(float{}); return; } break;
    case DT_FLOAT64: if (allow_float) { visit(double{}); return; } break;
    default: break;
  }
  const char* name = nifti_datatype_to_string(datatype);
  refuse(path, fmt::format("unsupported voxel datatype {} ({})", name ? name : "unknown", datatype));
}

void check_writable_name(const fs::path& path) {
  const std::string name = path.filename().string();
  auto ends_with = [&](const std::string& suffix) {
    return name.size() > suffix.size() &&
           name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  PROSTASIM_CHECK(ends_with(".nii") || ends_with(".nii.gz"), pipeline::UsageError,
                  fmt::format("{}: output NIfTI names must end in .nii or .nii.gz", path.string()));
}

// The single-file layout (header, the 4-byte extension flag, voxels) written through znzlib with
// every write and the close checked: nifti_image_write reports neither, so on a full disk it left
// a truncated .nii.gz under its final name. nifticlib still builds the header
// (nifti_convert_nim2n1hdr / nim2n2hdr) and znzlib compresses. (Debian 12's nifticlib also treats
// every type but NIFTI1_1 as a header/image pair, so it cannot write a single-file NIfTI-2.)
void write_single_file_nifti(const fs::path& temp, bool compressed, nifti_image& nim,
                             NiftiVersion version) {
  nifti_1_header header1{};
  nifti_2_header header2{};
  const void* header = nullptr;
  std::size_t header_bytes = 0;
  if (version == NiftiVersion::nifti1) {
    nim.nifti_type = NIFTI_FTYPE_NIFTI1_1;
    nim.iname_offset = static_cast<int64_t>(sizeof(nifti_1_header)) + 4;  // 348 + extender
    PROSTASIM_CHECK(nifti_convert_nim2n1hdr(&nim, &header1) == 0, pipeline::InternalError,
                    fmt::format("nifticlib cannot build a NIfTI-1 header for {}", temp.string()));
    header = &header1;
    header_bytes = sizeof(header1);
  } else {
    nim.nifti_type = NIFTI_FTYPE_NIFTI2_1;
    nim.iname_offset = static_cast<int64_t>(sizeof(nifti_2_header)) + 4;  // 540 + extender
    PROSTASIM_CHECK(nifti_convert_nim2n2hdr(&nim, &header2) == 0, pipeline::InternalError,
                    fmt::format("nifticlib cannot build a NIfTI-2 header for {}", temp.string()));
    // nifti_convert_nim2n2hdr leaves the magic's last four bytes zero; the standard wants them.
    std::memcpy(header2.magic, "n+2\0\r\n\032\n", 8);
    header = &header2;
    header_bytes = sizeof(header2);
  }
  detail::CapturedStderr captured;
  znzFile file = znzopen(temp.c_str(), "wb", compressed ? 1 : 0);
  if (znz_isnull(file)) {
    throw pipeline::InternalError(fmt::format("cannot create {}: {}{}", temp.string(), std::strerror(errno),
                                    nifticlib_said(captured)));
  }
  const char extender[4] = {0, 0, 0, 0};
  const std::size_t data_bytes = static_cast<std::size_t>(nim.nvox) * nim.nbyper;
  errno = 0;
  bool ok = znzwrite(header, 1, header_bytes, file) == header_bytes &&
            znzwrite(extender, 1, 4, file) == 4;
  // Large volumes in slices: znzwrite's gzwrite takes an unsigned int length.
  constexpr std::size_t chunk = std::size_t{1} << 26;
  for (std::size_t done = 0; ok && done < data_bytes; done += chunk) {
    const std::size_t n = std::min(chunk, data_bytes - done);
    ok = znzwrite(static_cast<const char*>(nim.data) + done, 1, n, file) == n;
  }
  const int write_errno = errno;
  const int closed = znzclose(file);
  const int close_errno = errno;
  if (!ok || closed != 0) {
    const int reason = !ok ? write_errno : close_errno;
    throw pipeline::InternalError(fmt::format("cannot write {}: {}", temp.string(),
                                    reason != 0 ? std::strerror(reason) : "short write"));
  }
}

void write_nifti(const fs::path& path, const ImageGeometry& geometry, int datatype,
                 const void* voxels, std::size_t bytes, NiftiVersion version) {
  quiet_nifticlib();
  check_writable_name(path);
  const Eigen::Matrix4d& affine = geometry.voxel_to_world;
  PROSTASIM_CHECK(affine.allFinite() && std::abs(affine.topLeftCorner<3, 3>().determinant()) > 0,
                  pipeline::InternalError, fmt::format("{}: singular voxel-to-world matrix", path.string()));
  const int64_t dims[8] = {3, geometry.dims[0], geometry.dims[1], geometry.dims[2], 1, 1, 1, 1};
  NiftiImagePtr nim(nifti_make_new_nim(dims, datatype, 1));
  PROSTASIM_CHECK(nim != nullptr, pipeline::InternalError, "nifticlib cannot create an image");
  PROSTASIM_CHECK(static_cast<std::size_t>(nim->nvox) * nim->nbyper == bytes, pipeline::InternalError,
                  "voxel buffer size does not match the image dimensions");
  std::memcpy(nim->data, voxels, bytes);

  const Eigen::Matrix3d linear = affine.topLeftCorner<3, 3>();
  nim->dx = nim->pixdim[1] = linear.col(0).norm();
  nim->dy = nim->pixdim[2] = linear.col(1).norm();
  nim->dz = nim->pixdim[3] = linear.col(2).norm();
  nim->xyz_units = NIFTI_UNITS_MM;
  nim->sform_code = NIFTI_XFORM_SCANNER_ANAT;
  nim->sto_xyz = to_nifti(affine);
  nim->sto_ijk = to_nifti(affine.inverse());
  nim->qform_code = NIFTI_XFORM_SCANNER_ANAT;
  double dx = 0, dy = 0, dz = 0;
  nifti_dmat44_to_quatern(nim->sto_xyz, &nim->quatern_b, &nim->quatern_c, &nim->quatern_d,
                          &nim->qoffset_x, &nim->qoffset_y, &nim->qoffset_z, &dx, &dy, &dz,
                          &nim->qfac);
  nim->qto_xyz = nifti_quatern_to_dmat44(nim->quatern_b, nim->quatern_c, nim->quatern_d,
                                         nim->qoffset_x, nim->qoffset_y, nim->qoffset_z, nim->dx,
                                         nim->dy, nim->dz, nim->qfac);
  nim->qto_ijk = to_nifti(to_eigen(nim->qto_xyz).inverse());
  std::snprintf(nim->descrip, sizeof(nim->descrip), "ProstaSim");

  pipeline::AtomicFile file(path);
  const std::string name = path.filename().string();
  const bool compressed = name.size() > 3 && name.compare(name.size() - 3, 3, ".gz") == 0;
  write_single_file_nifti(file.temp_path(), compressed, *nim, version);
  file.commit();
}

}  // namespace

NiftiHeaderInfo read_nifti_header(const fs::path& path, const NiftiReadLimits& limits) {
  NiftiHeaderInfo info;
  open_validated(path, limits, info);
  return info;
}

LabelImage read_label_image(const fs::path& path, const NiftiReadLimits& limits) {
  NiftiHeaderInfo info;
  NiftiImagePtr nim = open_validated(path, limits, info);
  require_single_volume(path, info);
  LabelImage image;
  image.geometry = info.geometry;
  load_voxels(path, *nim);
  image.voxels.resize(static_cast<std::size_t>(info.geometry.voxel_count()));
  const Scaling scaling = scaling_of(*nim);
  dispatch_datatype(path, nim->datatype, true, [&](auto tag) {
    convert_labels<decltype(tag)>(path, *nim, scaling, image.voxels);
  });
  return image;
}

IntensityImage read_intensity_image(const fs::path& path, const NiftiReadLimits& limits) {
  NiftiHeaderInfo info;
  NiftiImagePtr nim = open_validated(path, limits, info);
  require_single_volume(path, info);
  IntensityImage image;
  image.geometry = info.geometry;
  load_voxels(path, *nim);
  image.voxels.resize(static_cast<std::size_t>(info.geometry.voxel_count()));
  const Scaling scaling = scaling_of(*nim);
  dispatch_datatype(path, nim->datatype, true, [&](auto tag) {
    convert_intensities<decltype(tag)>(path, *nim, scaling, image.voxels);
  });
  return image;
}

void write_label_image(const fs::path& path, const LabelImage& image, NiftiVersion version) {
  PROSTASIM_CHECK(static_cast<std::int64_t>(image.voxels.size()) == image.geometry.voxel_count(),
                  pipeline::InternalError, "label image voxel count does not match its dimensions");
  bool fits_int16 = true;
  for (std::int32_t v : image.voxels) {
    if (v < std::numeric_limits<std::int16_t>::min() ||
        v > std::numeric_limits<std::int16_t>::max()) {
      fits_int16 = false;
      break;
    }
  }
  if (fits_int16) {
    std::vector<std::int16_t> narrow(image.voxels.begin(), image.voxels.end());
    write_nifti(path, image.geometry, DT_INT16, narrow.data(), narrow.size() * sizeof(std::int16_t),
                version);
  } else {
    write_nifti(path, image.geometry, DT_INT32, image.voxels.data(),
                image.voxels.size() * sizeof(std::int32_t), version);
  }
}

void write_intensity_image(const fs::path& path, const IntensityImage& image,
                           NiftiVersion version) {
  PROSTASIM_CHECK(static_cast<std::int64_t>(image.voxels.size()) == image.geometry.voxel_count(),
                  pipeline::InternalError, "intensity image voxel count does not match its dimensions");
  write_nifti(path, image.geometry, DT_FLOAT32, image.voxels.data(),
              image.voxels.size() * sizeof(float), version);
}

}  // namespace prostasim::segmentation
