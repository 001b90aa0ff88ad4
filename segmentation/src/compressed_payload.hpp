#pragma once
// A compressed NRRD payload ("gzip" or "bzip2") decoded with zlib or libbz2, the decoder's state
// freed on every path, and the stream checked to its end.
//
// Why not teem's own readers: teem 1.12 returns from their error paths without closing the
// stream (_nrrdEncodingBzip2_read without BZ2_bzReadClose: 3.7 MB lost for a stream compressed at
// level 9, whatever the file's size; _nrrdEncodingGzip_read without _nrrdGzClose: 56 KB), and
// both stop once the voxels are filled, before the stream's end, where gzip and bzip2 check their
// CRC: a damaged payload could be read as wrong voxels without a word.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>

namespace prostasim::segmentation {

enum class Compression { Gzip, Bzip2 };

// Decodes the stream that starts at the current position of `file`: the first `skip_bytes`
// decoded bytes are dropped (NRRD's "byte skip" counts decoded bytes for compressed encodings),
// the next `size` go to `out`, and the stream must end there (its checksum verified). Returns
// what is wrong, in words for a user (damaged, truncated, not this compression, shorter or longer
// than `size`), or nullopt.
std::optional<std::string> read_compressed_stream(Compression compression, std::FILE* file,
                                                  std::int64_t skip_bytes, char* out,
                                                  std::size_t size);

}  // namespace prostasim::segmentation
