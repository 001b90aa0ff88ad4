#include "compressed_payload.hpp"

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cstring>
#include <memory>
#include <vector>

#include <bzlib.h>
#include <fmt/format.h>
#include <zlib.h>

namespace prostasim::segmentation {
namespace {

// What one read from a decoder gave: `bytes` decoded, then either more to come, the stream's end
// (checksum verified), or a failure described by `problem`.
struct Decoded {
  enum class State { More, Ended, Failed };
  std::size_t bytes = 0;
  State state = State::More;
  std::string problem;
};

Decoded failed(std::string problem) { return {0, Decoded::State::Failed, std::move(problem)}; }

class StreamDecoder {
 public:
  virtual ~StreamDecoder() = default;
  virtual const char* name() const = 0;
  // Fills out[0, room) unless the stream ends or fails first; room is at most 1 GiB.
  virtual Decoded read(char* out, std::size_t room) = 0;
};

class Bzip2Decoder final : public StreamDecoder {
 public:
  explicit Bzip2Decoder(std::FILE* file) { stream_ = BZ2_bzReadOpen(&open_error_, file, 0, 0, nullptr, 0); }
  ~Bzip2Decoder() override {
    int ignored = BZ_OK;
    if (stream_ != nullptr) BZ2_bzReadClose(&ignored, stream_);  // frees the decoder, always
  }
  const char* name() const override { return "bzip2"; }
  Decoded read(char* out, std::size_t room) override {
    if (stream_ == nullptr) return failed(problem(open_error_));
    int error = BZ_OK;
    const int got = BZ2_bzRead(&error, stream_, out, static_cast<int>(room));
    if (error == BZ_OK) return {static_cast<std::size_t>(got), Decoded::State::More, ""};
    if (error == BZ_STREAM_END) return {static_cast<std::size_t>(got), Decoded::State::Ended, ""};
    return failed(problem(error));
  }

 private:
  static std::string problem(int error) {
    switch (error) {
      case BZ_DATA_ERROR_MAGIC: return "are not bzip2 data (no bzip2 signature \"BZh\")";
      case BZ_DATA_ERROR: return "are damaged (bzip2 reports a checksum or code that does not match)";
      case BZ_UNEXPECTED_EOF: return "end early (a truncated file)";
      case BZ_MEM_ERROR: return "cannot be decoded: bzip2 cannot allocate its memory";
      case BZ_IO_ERROR: return fmt::format("cannot be read: {}", std::strerror(errno));
      default: return fmt::format("cannot be decoded: bzip2 error {}", error);
    }
  }
  BZFILE* stream_ = nullptr;
  int open_error_ = BZ_OK;
};

class GzipDecoder final : public StreamDecoder {
 public:
  explicit GzipDecoder(std::FILE* file) : file_(file), input_(std::size_t{1} << 16) {
    // 15 + 32: a gzip (or zlib) header, detected; zlib checks the trailer's CRC and length.
    open_error_ = inflateInit2(&stream_, 15 + 32);
  }
  ~GzipDecoder() override {
    if (open_error_ == Z_OK) inflateEnd(&stream_);  // frees the decoder, always
  }
  const char* name() const override { return "gzip"; }
  Decoded read(char* out, std::size_t room) override {
    if (open_error_ != Z_OK) return failed("cannot be decoded: zlib cannot start");
    stream_.next_out = reinterpret_cast<Bytef*>(out);
    stream_.avail_out = static_cast<uInt>(room);
    while (true) {
      if (stream_.avail_in == 0) {
        const std::size_t got = std::fread(input_.data(), 1, input_.size(), file_);
        if (got == 0) {
          if (std::ferror(file_)) return failed(fmt::format("cannot be read: {}", std::strerror(errno)));
          return failed("end early (a truncated file)");
        }
        stream_.next_in = input_.data();
        stream_.avail_in = static_cast<uInt>(got);
      }
      const int status = inflate(&stream_, Z_NO_FLUSH);
      const std::size_t produced = room - stream_.avail_out;
      if (status == Z_STREAM_END) return {produced, Decoded::State::Ended, ""};
      if (status == Z_DATA_ERROR || status == Z_NEED_DICT) {
        return failed(fmt::format("are damaged (zlib: {})", stream_.msg != nullptr ? stream_.msg : "data error"));
      }
      if (status == Z_MEM_ERROR) return failed("cannot be decoded: zlib cannot allocate its memory");
      if (stream_.avail_out == 0) return {produced, Decoded::State::More, ""};
      // Z_OK or Z_BUF_ERROR with room left: inflate wants more input.
    }
  }

 private:
  std::FILE* file_;
  std::vector<Bytef> input_;
  z_stream stream_{};
  int open_error_ = Z_OK;
};

}  // namespace

std::optional<std::string> read_compressed_stream(Compression compression, std::FILE* file,
                                                  std::int64_t skip_bytes, char* out,
                                                  std::size_t size) {
  std::unique_ptr<StreamDecoder> decoder;
  if (compression == Compression::Bzip2) {
    decoder = std::make_unique<Bzip2Decoder>(file);
  } else {
    decoder = std::make_unique<GzipDecoder>(file);
  }
  const auto skip = static_cast<std::size_t>(std::max<std::int64_t>(skip_bytes, 0));
  const std::size_t wanted = skip + size;
  std::vector<char> skipped(std::min<std::size_t>(skip, std::size_t{1} << 20));
  std::size_t decoded = 0;
  Decoded last;
  // The skip and the voxels are decoded in pieces of at most 1 GiB (the libraries count in int).
  while (decoded < wanted && last.state == Decoded::State::More) {
    const bool skipping = decoded < skip;
    char* target = skipping ? skipped.data() : out + (decoded - skip);
    const std::size_t room = skipping ? std::min(skipped.size(), skip - decoded) : wanted - decoded;
    last = decoder->read(target, std::min<std::size_t>(room, std::size_t{1} << 30));
    decoded += last.bytes;
  }
  if (last.state == Decoded::State::More) {
    // The voxels are all there, but gzip and bzip2 check their CRC at the stream's end: the
    // stream must end here. One byte more is asked for; the end gives none.
    char beyond = 0;
    last = decoder->read(&beyond, 1);
    if (last.bytes > 0) {
      return fmt::format("the {} data hold more than the {} decoded bytes the header declares ({} "
                         "bytes skipped, then {} bytes of voxels): the sizes or the type are wrong",
                         decoder->name(), wanted, skip, size);
    }
  }
  if (last.state == Decoded::State::Failed) {
    return fmt::format("the {} data {}, after {} of {} decoded bytes", decoder->name(), last.problem,
                       decoded, wanted);
  }
  if (decoded < wanted) {
    return fmt::format("the {} data hold {} decoded bytes; the header declares {} ({} bytes "
                       "skipped, then {} bytes of voxels)",
                       decoder->name(), decoded, wanted, skip, size);
  }
  return std::nullopt;
}

}  // namespace prostasim::segmentation
