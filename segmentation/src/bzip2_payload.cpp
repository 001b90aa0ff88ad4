#include "bzip2_payload.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <memory>
#include <vector>

#include <bzlib.h>
#include <fmt/format.h>

namespace prostasim::segmentation {
namespace {

// BZ2_bzReadClose frees the decoder's state; it must run whatever the stream holds.
struct Bzip2Closer {
  void operator()(BZFILE* stream) const {
    int ignored = BZ_OK;
    BZ2_bzReadClose(&ignored, stream);
  }
};
using Bzip2Stream = std::unique_ptr<BZFILE, Bzip2Closer>;

std::string decoding_problem(int error, std::size_t decoded, std::size_t wanted) {
  switch (error) {
    case BZ_DATA_ERROR_MAGIC:
      return "the payload is not bzip2 data (it does not start with the bzip2 signature \"BZh\")";
    case BZ_DATA_ERROR:
      return fmt::format("the bzip2 data are damaged (a checksum or code does not match) after {} "
                         "of {} decoded bytes",
                         decoded, wanted);
    case BZ_UNEXPECTED_EOF:
      return fmt::format("the bzip2 data end early (a truncated file) after {} of {} decoded bytes",
                         decoded, wanted);
    case BZ_MEM_ERROR: return "bzip2 cannot allocate its decoding memory";
    case BZ_IO_ERROR: return fmt::format("reading the file failed: {}", std::strerror(errno));
    default: return fmt::format("bzip2 reports error {} after {} decoded bytes", error, decoded);
  }
}

}  // namespace

std::optional<std::string> read_bzip2_stream(std::FILE* file, std::int64_t skip_bytes, char* out,
                                             std::size_t size) {
  int error = BZ_OK;
  BZFILE* opened = BZ2_bzReadOpen(&error, file, 0, 0, nullptr, 0);
  if (opened == nullptr) return decoding_problem(error, 0, size);
  const Bzip2Stream stream(opened);
  const auto skip = static_cast<std::size_t>(std::max<std::int64_t>(skip_bytes, 0));
  const std::size_t wanted = skip + size;
  std::vector<char> skipped(std::min<std::size_t>(skip, std::size_t{1} << 20));
  std::size_t decoded = 0;
  // BZ2_bzRead takes an int length: the skip and the voxels are read in pieces of at most 1 GiB.
  while (decoded < wanted) {
    const bool skipping = decoded < skip;
    char* target = skipping ? skipped.data() : out + (decoded - skip);
    const std::size_t room = skipping ? std::min(skipped.size(), skip - decoded) : wanted - decoded;
    const int piece = static_cast<int>(std::min<std::size_t>(room, std::size_t{1} << 30));
    const int got = BZ2_bzRead(&error, stream.get(), target, piece);
    if (error != BZ_OK && error != BZ_STREAM_END) return decoding_problem(error, decoded, wanted);
    decoded += static_cast<std::size_t>(got);
    if (error == BZ_STREAM_END) break;
  }
  if (error == BZ_OK) {
    // The voxels are all there, but bzip2 checks a block's CRC only when the block ends: the
    // stream must end here. One byte more is asked for (bzip2's end marker then gives none).
    char beyond = 0;
    if (BZ2_bzRead(&error, stream.get(), &beyond, 1) > 0) {
      return fmt::format("the bzip2 data hold more than the {} decoded bytes the header declares "
                         "({} bytes skipped, then {} bytes of voxels): the sizes or the type are wrong",
                         wanted, skip, size);
    }
    if (error != BZ_STREAM_END) return decoding_problem(error, decoded, wanted);
  }
  if (decoded < wanted) {
    return fmt::format("the bzip2 data hold {} decoded bytes; the header declares {} ({} bytes "
                       "skipped, then {} bytes of voxels)",
                       decoded, wanted, skip, size);
  }
  return std::nullopt;
}

}  // namespace prostasim::segmentation
