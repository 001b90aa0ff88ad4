// Crafted NIfTI headers an attacker or a broken converter produces: each must be refused with an
// InputError naming the file and the problem (never a crash, an infinite frame or gigabytes of
// allocation). The headers are built here with nifticlib's own structs, byte-swapped by hand
// where a test needs an inconsistent byte order.
#include <gtest/gtest.h>

#include <nifti2_io.h>

#include <cfloat>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include "peer_support.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/nifti_io.hpp"
#include "error_message.hpp"

namespace prostasim::segmentation {
namespace {
namespace fs = std::filesystem;

using testing::input_error_message;

nifti_2_header nifti2_header(std::int64_t nx, std::int64_t ny, std::int64_t nz, short datatype,
                             short bitpix) {
  nifti_2_header h{};
  h.sizeof_hdr = 540;
  std::memcpy(h.magic, "n+2\0\r\n\032\n", 8);
  h.datatype = datatype;
  h.bitpix = bitpix;
  h.dim[0] = 3;
  h.dim[1] = nx;
  h.dim[2] = ny;
  h.dim[3] = nz;
  for (int d = 4; d < 8; ++d) h.dim[d] = 1;
  for (int d = 0; d < 8; ++d) h.pixdim[d] = 1.0;
  h.vox_offset = 544;
  h.scl_slope = 1.0;
  h.xyzt_units = NIFTI_UNITS_MM;
  return h;
}

nifti_1_header nifti1_header(short nx, short ny, short nz, short datatype, short bitpix) {
  nifti_1_header h{};
  h.sizeof_hdr = 348;
  std::memcpy(h.magic, "n+1\0", 4);
  h.datatype = datatype;
  h.bitpix = bitpix;
  h.dim[0] = 3;
  h.dim[1] = nx;
  h.dim[2] = ny;
  h.dim[3] = nz;
  for (int d = 4; d < 8; ++d) h.dim[d] = 1;
  for (int d = 0; d < 8; ++d) h.pixdim[d] = 1.0f;
  h.vox_offset = 352.0f;
  h.scl_slope = 1.0f;
  h.xyzt_units = NIFTI_UNITS_MM;
  return h;
}

// Header, the 4-byte extension flag, then the voxel bytes; gzip-compressed for ".gz" names.
template <typename Header>
void write_crafted(const fs::path& path, const Header& header, const std::string& voxels) {
  std::string bytes(reinterpret_cast<const char*>(&header), sizeof(Header));
  bytes.append(4, '\0');
  bytes += voxels;
  const std::string name = path.filename().string();
  const bool gz = name.size() > 3 && name.compare(name.size() - 3, 3, ".gz") == 0;
  znzFile file = znzopen(path.c_str(), "wb", gz ? 1 : 0);
  ASSERT_FALSE(znz_isnull(file));
  ASSERT_EQ(znzwrite(bytes.data(), 1, bytes.size(), file), bytes.size());
  ASSERT_EQ(znzclose(file), 0);
}

std::string zero_voxels(std::size_t bytes) { return std::string(bytes, '\0'); }

class CraftedNifti : public ::testing::Test {
 protected:
  testing::ScratchDir scratch_{"nifti_hostile"};
  fs::path file(const std::string& name) const { return scratch_.path() / name; }
};

TEST_F(CraftedNifti, ConsistentBigEndianNifti2IsRead) {
  // The control: a header wholly in the other byte order is a valid file.
  nifti_2_header h = nifti2_header(4, 3, 2, DT_INT16, 16);
  swap_nifti_header(&h, 2);
  std::string voxels(24 * 2, '\0');
  voxels[1] = 5;  // big-endian int16 5 at voxel 0
  write_crafted(file("big_endian.nii"), h, voxels);
  const segmentation::LabelImage image = segmentation::read_label_image(file("big_endian.nii"));
  EXPECT_EQ(image.geometry.dims, (std::array<std::int64_t, 3>{4, 3, 2}));
  EXPECT_EQ(image.voxels[0], 5);
}

TEST_F(CraftedNifti, Nifti2WhoseSizeFieldAloneHasTheOtherByteOrderIsRefused) {
  // nifticlib decides a NIfTI-2 header's byte order from sizeof_hdr and then trusts dim[0]: both
  // of these crashed every reader with SIGSEGV before our checks followed its reading.
  nifti_2_header swapped_but_size = nifti2_header(4, 3, 2, DT_INT16, 16);
  swap_nifti_header(&swapped_but_size, 2);
  swapped_but_size.sizeof_hdr = 540;
  write_crafted(file("big_endian_but_size.nii"), swapped_but_size, zero_voxels(48));
  nifti_2_header only_size = nifti2_header(4, 3, 2, DT_INT16, 16);
  nifti_swap_4bytes(1, &only_size.sizeof_hdr);
  write_crafted(file("only_size_swapped.nii"), only_size, zero_voxels(48));
  for (const char* name : {"big_endian_but_size.nii", "only_size_swapped.nii"}) {
    SCOPED_TRACE(name);
    const std::string message = input_error_message([&] { segmentation::read_label_image(file(name)); });
    EXPECT_NE(message.find(file(name).string()), std::string::npos) << message;
    EXPECT_NE(message.find("byte order is inconsistent"), std::string::npos) << message;
    EXPECT_NE(input_error_message([&] { segmentation::read_nifti_header(file(name)); }), "NO EXCEPTION");
  }
}

TEST_F(CraftedNifti, HugeFiniteAffineIsRefused) {
  nifti_2_header h = nifti2_header(4, 3, 2, DT_UINT8, 8);
  h.sform_code = NIFTI_XFORM_SCANNER_ANAT;
  h.srow_x[0] = 1e200;
  h.srow_y[1] = 1.0;
  h.srow_z[2] = 1.0;
  write_crafted(file("srow_1e200.nii"), h, zero_voxels(24));
  nifti_1_header h1 = nifti1_header(4, 3, 2, DT_UINT8, 8);
  h1.sform_code = NIFTI_XFORM_SCANNER_ANAT;
  h1.srow_x[0] = 3e38f;
  h1.srow_y[1] = 3e38f;
  h1.srow_z[2] = 3e38f;
  write_crafted(file("sform_3e38.nii"), h1, zero_voxels(24));
  nifti_1_header far = nifti1_header(4, 3, 2, DT_UINT8, 8);
  far.sform_code = NIFTI_XFORM_SCANNER_ANAT;
  far.srow_x[0] = far.srow_y[1] = far.srow_z[2] = 1.0f;
  far.srow_x[3] = 1e30f;  // a sane voxel size, an origin 10^27 m away
  write_crafted(file("origin_1e30.nii"), far, zero_voxels(24));
  for (const char* name : {"srow_1e200.nii", "sform_3e38.nii", "origin_1e30.nii"}) {
    SCOPED_TRACE(name);
    const std::string message = input_error_message([&] { segmentation::read_label_image(file(name)); });
    EXPECT_NE(message.find(file(name).string()), std::string::npos) << message;
    EXPECT_NE(message.find("damaged header"), std::string::npos) << message;
  }
}

TEST_F(CraftedNifti, TwoDimensionalFileIsRefusedAsTwoDimensional) {
  nifti_1_header h = nifti1_header(30, 30, 0, DT_UINT8, 8);
  h.dim[0] = 2;
  write_crafted(file("slice_2d.nii"), h, zero_voxels(900));
  const std::string message = input_error_message([&] { segmentation::read_label_image(file("slice_2d.nii")); });
  EXPECT_NE(message.find("2-D image"), std::string::npos) << message;
  // The header reader reports the unused third dimension as 1 (the standard), never 0.
  EXPECT_EQ(segmentation::read_nifti_header(file("slice_2d.nii")).geometry.dims[2], 1);
}

TEST_F(CraftedNifti, Float64BeyondFloat32RangeIsRefusedNotInfinite) {
  nifti_1_header h = nifti1_header(2, 1, 1, DT_FLOAT64, 64);
  const double values[2] = {1.0, 1e300};
  write_crafted(file("beyond_float.nii"), h,
                std::string(reinterpret_cast<const char*>(values), sizeof values));
  const std::string message =
      input_error_message([&] { segmentation::read_intensity_image(file("beyond_float.nii")); });
  EXPECT_NE(message.find("float32 range"), std::string::npos) << message;
  const double fine[2] = {1.0, static_cast<double>(FLT_MAX)};
  write_crafted(file("float_max.nii"), h,
                std::string(reinterpret_cast<const char*>(fine), sizeof fine));
  EXPECT_EQ(segmentation::read_intensity_image(file("float_max.nii")).voxels[1], FLT_MAX);
}

TEST_F(CraftedNifti, TinyGzipDeclaringAHugeVolumeIsRefusedBeforeLoading) {
  // 512^3 int16 voxels (256 MiB) declared in a .gz of about a hundred bytes: refused from the
  // sizes alone (deflate expands at most 1032-fold), not after allocating and inflating.
  nifti_1_header h = nifti1_header(512, 512, 512, DT_INT16, 16);
  write_crafted(file("bomb.nii.gz"), h, "");
  ASSERT_LT(fs::file_size(file("bomb.nii.gz")), 200u);
  const std::string message = input_error_message([&] { segmentation::read_label_image(file("bomb.nii.gz")); });
  EXPECT_NE(message.find("holds at most"), std::string::npos) << message;
  // The datatype is checked before any voxel is read, too.
  nifti_1_header rgb = nifti1_header(512, 512, 512, DT_RGB24, 24);
  write_crafted(file("bomb_rgb.nii.gz"), rgb, "");
  const std::string rgb_message =
      input_error_message([&] { segmentation::read_label_image(file("bomb_rgb.nii.gz")); });
  EXPECT_NE(rgb_message.find("unsupported voxel datatype"), std::string::npos) << rgb_message;
}

TEST_F(CraftedNifti, ShortNifti2IsCalledTruncatedNotBadMagic) {
  const nifti_2_header h = nifti2_header(4, 3, 2, DT_UINT8, 8);
  const std::string bytes(reinterpret_cast<const char*>(&h), 400);
  std::ofstream(file("short_nifti2.nii"), std::ios::binary) << bytes;
  const std::string message =
      input_error_message([&] { segmentation::read_label_image(file("short_nifti2.nii")); });
  EXPECT_NE(message.find("truncated"), std::string::npos) << message;
  EXPECT_NE(message.find("NIfTI-2 header is 540 bytes"), std::string::npos) << message;
  EXPECT_EQ(message.find("magic"), std::string::npos) << message;
}

TEST_F(CraftedNifti, NifticlibsOwnErrorLinesDoNotReachStderr) {
  // A .nii.gz whose gzip stream is cut: nifticlib's voxel reader prints "** ERROR" lines of its
  // own; our message carries them and stderr stays clean.
  nifti_1_header h = nifti1_header(32, 32, 16, DT_INT16, 16);
  std::string voxels(32 * 32 * 16 * 2, '\0');
  unsigned state = 3;
  for (auto& c : voxels) c = static_cast<char>((state = state * 1103515245u + 12345u) >> 24);
  write_crafted(file("whole.nii.gz"), h, voxels);
  const std::string whole = [&] {
    std::ifstream in(file("whole.nii.gz"), std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }();
  std::ofstream(file("cut.nii.gz"), std::ios::binary) << whole.substr(0, whole.size() / 2);
  ::testing::internal::CaptureStderr();
  const std::string message = input_error_message([&] { segmentation::read_label_image(file("cut.nii.gz")); });
  const std::string printed = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(message.find(file("cut.nii.gz").string()), std::string::npos) << message;
  EXPECT_NE(message.find("truncated"), std::string::npos) << message;
  EXPECT_EQ(printed, "");
  // A datatype code nifticlib does not know: it prints "** ERROR: nifti_convert_n1hdr2nim: bad
  // datatype" whatever its debug level; the line now ends up in our message only.
  nifti_1_header unknown = nifti1_header(4, 3, 2, 12345, 8);
  write_crafted(file("unknown_datatype.nii"), unknown, zero_voxels(24));
  ::testing::internal::CaptureStderr();
  const std::string unknown_message =
      input_error_message([&] { segmentation::read_label_image(file("unknown_datatype.nii")); });
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  EXPECT_NE(unknown_message.find("nifticlib: nifti_convert_n1hdr2nim: bad datatype"),
            std::string::npos)
      << unknown_message;
}

TEST_F(CraftedNifti, DamagedGzipStreamIsAnInputError) {
  // Found by fuzz_nifti_labels: gzread's -1 for a damaged deflate stream came back from znzread
  // as a huge size_t and ended in std::length_error (exit 1) instead of a refusal.
  nifti_1_header h = nifti1_header(4, 3, 2, DT_UINT8, 8);
  write_crafted(file("good.nii.gz"), h, zero_voxels(24));
  std::string bytes = [&] {
    std::ifstream in(file("good.nii.gz"), std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }();
  for (std::size_t i = 10; i < 40 && i < bytes.size(); ++i) bytes[i] = static_cast<char>(0xff);
  std::ofstream(file("damaged.nii.gz"), std::ios::binary) << bytes;
  const std::string message = input_error_message([&] { segmentation::read_label_image(file("damaged.nii.gz")); });
  EXPECT_NE(message.find("damaged.nii.gz"), std::string::npos) << message;
  EXPECT_EQ(message.find("WRONG EXCEPTION"), std::string::npos) << message;
}

TEST_F(CraftedNifti, NonsenseVoxOffsetIsRefused) {
  nifti_1_header h = nifti1_header(4, 3, 2, DT_UINT8, 8);
  h.vox_offset = std::numeric_limits<float>::quiet_NaN();
  write_crafted(file("nan_offset.nii"), h, zero_voxels(24));
  const std::string message =
      input_error_message([&] { segmentation::read_label_image(file("nan_offset.nii")); });
  EXPECT_NE(message.find("vox_offset"), std::string::npos) << message;
}

}  // namespace
}  // namespace prostasim::segmentation
