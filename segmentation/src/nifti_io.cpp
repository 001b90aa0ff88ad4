#include "prostasim/segmentation/nifti_io.hpp"

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <type_traits>

#include <fmt/format.h>
#include <nifti2_io.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim {
namespace fs = std::filesystem;

namespace {

constexpr std::int64_t nifti1_header_bytes = 348;

struct NiftiImageDeleter {
  void operator()(nifti_image* image) const { nifti_image_free(image); }
};
using NiftiImagePtr = std::unique_ptr<nifti_image, NiftiImageDeleter>;

// nifticlib prints its own "** ERROR" lines; our InputError messages say the same thing once,
// naming the file, so silence the library.
void quiet_nifticlib() {
  static const bool once = [] {
    nifti_set_debug_level(0);
    return true;
  }();
  (void)once;
}

[[noreturn]] void refuse(const fs::path& path, const std::string& problem) {
  throw InputError(fmt::format("{}: {}", path.string(), problem));
}

bool has_gzip_extension(const fs::path& path) {
  const std::string name = path.filename().string();
  return name.size() > 3 && name.compare(name.size() - 3, 3, ".gz") == 0;
}

// dim[0..7] from either header version, as int64.
struct RawHeader {
  int version = 0;
  std::array<std::int64_t, 8> dim{};
  int datatype = 0;
  int intent_code = 0;
};

RawHeader read_raw_header(const fs::path& path) {
  quiet_nifticlib();
  std::error_code ec;
  if (!fs::exists(path, ec)) refuse(path, "file not found");
  if (fs::is_directory(path, ec)) refuse(path, "is a folder, not a NIfTI file");
  const bool compressed = has_gzip_extension(path);
  if (!compressed) {
    const auto size = static_cast<std::int64_t>(fs::file_size(path, ec));
    if (!ec && size < nifti1_header_bytes) {
      refuse(path, fmt::format("truncated or not NIfTI: {} bytes, shorter than a NIfTI-1 header "
                               "({} bytes)",
                               size, nifti1_header_bytes));
    }
  }
  int version = -1;
  // check = 0: nifticlib's check runs before byte-swapping and complains on stderr about valid
  // big-endian files; nifti_image_read validates the header fully right after this.
  void* header = nifti_read_header(path.c_str(), &version, 0);
  if (header == nullptr) {
    refuse(path, compressed ? "not a NIfTI-1/NIfTI-2 file (bad magic or size field), or its "
                              "compressed header is truncated"
                            : "not a NIfTI-1/NIfTI-2 file (bad magic or header size field)");
  }
  // The header's byte order is told by dim[0] lying outside 1..7; nifti_read_header leaves the
  // header as stored, so swap it here (nifti_image_read swaps on its own).
  auto dim0_is_native = [&] {
    const std::int64_t dim0 = version == 2 ? static_cast<const nifti_2_header*>(header)->dim[0]
                                           : static_cast<const nifti_1_header*>(header)->dim[0];
    return dim0 >= 1 && dim0 <= 7;
  };
  if ((version == 1 || version == 2) && !dim0_is_native()) swap_nifti_header(header, version);
  RawHeader raw;
  raw.version = version;
  auto magic_is = [&](const char* magic, const char* pair_magic) {
    const char* stored = version == 2 ? static_cast<const nifti_2_header*>(header)->magic
                                      : static_cast<const nifti_1_header*>(header)->magic;
    return std::strncmp(stored, magic, 4) == 0 || std::strncmp(stored, pair_magic, 4) == 0;
  };
  if ((version == 1 && !magic_is("n+1", "ni1")) || (version == 2 && !magic_is("n+2", "ni2"))) {
    version = 0;  // ANALYZE 7.5 shares NIfTI-1's header size but has no magic
  }
  if (version == 1) {
    const auto* h = static_cast<const nifti_1_header*>(header);
    for (int d = 0; d < 8; ++d) raw.dim[d] = h->dim[d];
    raw.datatype = h->datatype;
    raw.intent_code = h->intent_code;
  } else if (version == 2) {
    const auto* h = static_cast<const nifti_2_header*>(header);
    for (int d = 0; d < 8; ++d) raw.dim[d] = h->dim[d];
    raw.datatype = h->datatype;
    raw.intent_code = h->intent_code;
  }
  std::free(header);
  if (version != 1 && version != 2) {
    refuse(path, "not a NIfTI-1/NIfTI-2 file (no NIfTI magic: ANALYZE 7.5 or another format, "
                 "without a world frame)");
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

ImageGeometry geometry_from(const fs::path& path, const nifti_image& nim, std::string& source) {
  ImageGeometry geometry;
  geometry.dims = {nim.nx, nim.ny, nim.nz};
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
  if (!affine.allFinite() || !(std::abs(linear.determinant()) > 0.0)) {
    refuse(path, fmt::format("the {} voxel-to-world matrix is singular or not finite", source));
  }
  geometry.voxel_to_world = affine;
  for (int a = 0; a < 3; ++a) geometry.spacing_mm[a] = linear.col(a).norm();
  return geometry;
}

NiftiImagePtr open_validated(const fs::path& path, const NiftiReadLimits& limits,
                             NiftiHeaderInfo& info) {
  const RawHeader raw = read_raw_header(path);
  validate_dimensions(path, raw, limits);
  NiftiImagePtr nim(nifti_image_read(path.c_str(), 0));
  if (!nim) refuse(path, "nifticlib cannot read the header");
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
  for (int d = 1; d <= 7; ++d) info.dims[d - 1] = d <= raw.dim[0] ? raw.dim[d] : 1;
  info.sform_code = nim->sform_code;
  info.qform_code = nim->qform_code;
  info.intent_code = nim->intent_code;
  info.geometry = geometry_from(path, *nim, info.frame_source);
  return nim;
}

void require_single_volume(const fs::path& path, const NiftiHeaderInfo& info) {
  if (info.dims[3] > 1) {
    refuse(path, fmt::format("is 4-D with {} volumes; a label map or image must be one 3-D volume",
                             info.dims[3]));
  }
}

// nifti_image_load (nifti_read_buffer) silently turns NaN and infinities in float data into 0, so a
// label map with NaN would pass as background. Float voxels are read as stored, through znzlib.
void load_float_voxels_as_stored(const fs::path& path, nifti_image& nim) {
  const std::size_t bytes = static_cast<std::size_t>(nim.nvox) * nim.nbyper;
  void* data = std::malloc(bytes);  // nifti_image_free releases it with free()
  if (data == nullptr) refuse(path, fmt::format("cannot allocate {} bytes", bytes));
  nim.data = data;
  znzFile file = znzopen(nim.iname, "rb", nifti_is_gzfile(nim.iname));
  if (znz_isnull(file)) refuse(path, fmt::format("cannot open the voxel data file {}", nim.iname));
  std::size_t read = 0;
  // gzseek returns the new offset, fseek 0: both are non-negative on success.
  if (znzseek(file, static_cast<znz_off_t>(nim.iname_offset), SEEK_SET) >= 0) {
    read = znzread(data, 1, bytes, file);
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
  if (nim.iname != nullptr && !nifti_is_gzfile(nim.iname)) {
    std::error_code ec;
    const auto size = static_cast<std::int64_t>(fs::file_size(nim.iname, ec));
    if (ec) refuse(path, fmt::format("cannot open the voxel data file {}", nim.iname));
    const std::int64_t needed = nim.iname_offset + nim.nvox * nim.nbyper;
    if (size < needed) {
      refuse(path, fmt::format("truncated: {} bytes of header and voxels expected, {} found", needed,
                               size));
    }
  }
  if (nim.datatype == DT_FLOAT32 || nim.datatype == DT_FLOAT64) {
    load_float_voxels_as_stored(path, nim);
    return;
  }
  if (nifti_image_load(&nim) != 0 || nim.data == nullptr) {
    refuse(path, "truncated or unreadable voxel data");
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

fs::path temp_path_with_same_extension(const fs::path& target) {
  // nifticlib decides compression and format from the name: keep ".nii" / ".nii.gz" at the end.
  static std::atomic<unsigned> counter{0};
  const std::string name = fmt::format(".tmp.{}.{}.{}", static_cast<long>(::getpid()), counter++,
                                       target.filename().string());
  return target.parent_path() / name;
}

void check_writable_name(const fs::path& path) {
  const std::string name = path.filename().string();
  auto ends_with = [&](const std::string& suffix) {
    return name.size() > suffix.size() &&
           name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  PROSTASIM_CHECK(ends_with(".nii") || ends_with(".nii.gz"), UsageError,
                  fmt::format("{}: output NIfTI names must end in .nii or .nii.gz", path.string()));
}

// Debian 12's nifticlib treats every type but NIFTI1_1 as a header/image pair, so for a ".nii"
// NIfTI-2 it writes the voxels over the header it has just written. Here nifticlib still builds
// the NIfTI-2 header (nifti_convert_nim2n2hdr) and znzlib compresses; we only put header, the
// empty extension flag and the voxels one after the other, as the single-file layout defines.
void write_single_file_nifti2(const fs::path& temp, nifti_image& nim) {
  nim.nifti_type = NIFTI_FTYPE_NIFTI2_1;
  nim.iname_offset = static_cast<int64_t>(sizeof(nifti_2_header)) + 4;  // 544 + extender
  nifti_2_header header{};
  PROSTASIM_CHECK(nifti_convert_nim2n2hdr(&nim, &header) == 0, InternalError,
                  fmt::format("nifticlib cannot build a NIfTI-2 header for {}", temp.string()));
  // nifti_convert_nim2n2hdr leaves the magic's last four bytes zero; the standard wants them.
  std::memcpy(header.magic, "n+2\0\r\n\032\n", 8);
  znzFile file = znzopen(temp.c_str(), "wb", nifti_is_gzfile(temp.c_str()));
  PROSTASIM_CHECK(!znz_isnull(file), InternalError,
                  fmt::format("cannot open {} for writing", temp.string()));
  const char extender[4] = {0, 0, 0, 0};
  const std::size_t data_bytes = static_cast<std::size_t>(nim.nvox) * nim.nbyper;
  const bool ok = znzwrite(&header, 1, sizeof(header), file) == sizeof(header) &&
                  znzwrite(extender, 1, 4, file) == 4 &&
                  znzwrite(nim.data, 1, data_bytes, file) == data_bytes;
  const int closed = znzclose(file);
  PROSTASIM_CHECK(ok && closed == 0, InternalError,
                  fmt::format("cannot write {}", temp.string()));
}

void write_nifti(const fs::path& path, const ImageGeometry& geometry, int datatype,
                 const void* voxels, std::size_t bytes, NiftiVersion version) {
  quiet_nifticlib();
  check_writable_name(path);
  const Eigen::Matrix4d& affine = geometry.voxel_to_world;
  PROSTASIM_CHECK(affine.allFinite() && std::abs(affine.topLeftCorner<3, 3>().determinant()) > 0,
                  InternalError, fmt::format("{}: singular voxel-to-world matrix", path.string()));
  const int64_t dims[8] = {3, geometry.dims[0], geometry.dims[1], geometry.dims[2], 1, 1, 1, 1};
  NiftiImagePtr nim(nifti_make_new_nim(dims, datatype, 1));
  PROSTASIM_CHECK(nim != nullptr, InternalError, "nifticlib cannot create an image");
  PROSTASIM_CHECK(static_cast<std::size_t>(nim->nvox) * nim->nbyper == bytes, InternalError,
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

  std::error_code ec;
  if (path.has_parent_path()) fs::create_directories(path.parent_path(), ec);
  const fs::path temp = temp_path_with_same_extension(path);
  struct TempGuard {
    fs::path path;
    bool keep = false;
    ~TempGuard() {
      std::error_code ignored;
      if (!keep) fs::remove(path, ignored);
    }
  } guard{temp};
  nim->nifti_type = NIFTI_FTYPE_NIFTI1_1;
  PROSTASIM_CHECK(nifti_set_filenames(nim.get(), temp.c_str(), 0, 1) == 0, InternalError,
                  fmt::format("nifticlib refuses the file name {}", temp.string()));
  if (version == NiftiVersion::nifti1) {
    nifti_image_write(nim.get());
  } else {
    write_single_file_nifti2(temp, *nim);
  }
  const auto written = fs::file_size(temp, ec);
  PROSTASIM_CHECK(!ec && written > 0, InternalError,
                  fmt::format("cannot write {} (nifticlib wrote nothing)", temp.string()));
  fs::rename(temp, path, ec);
  PROSTASIM_CHECK(!ec, InternalError,
                  fmt::format("cannot move {} into place: {}", path.string(), ec.message()));
  guard.keep = true;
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
  image.voxels.resize(static_cast<std::size_t>(info.geometry.voxel_count()));
  load_voxels(path, *nim);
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
  image.voxels.resize(static_cast<std::size_t>(info.geometry.voxel_count()));
  load_voxels(path, *nim);
  const Scaling scaling = scaling_of(*nim);
  dispatch_datatype(path, nim->datatype, true, [&](auto tag) {
    convert_intensities<decltype(tag)>(path, *nim, scaling, image.voxels);
  });
  return image;
}

void write_label_image(const fs::path& path, const LabelImage& image, NiftiVersion version) {
  PROSTASIM_CHECK(static_cast<std::int64_t>(image.voxels.size()) == image.geometry.voxel_count(),
                  InternalError, "label image voxel count does not match its dimensions");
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
                  InternalError, "intensity image voxel count does not match its dimensions");
  write_nifti(path, image.geometry, DT_FLOAT32, image.voxels.data(),
              image.voxels.size() * sizeof(float), version);
}

}  // namespace prostasim
