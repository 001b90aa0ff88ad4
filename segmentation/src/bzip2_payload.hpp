#pragma once
// A NRRD "bzip2" payload decoded with libbz2, whose stream is closed on every path.
//
// Why not teem's own bzip2 reader: teem 1.12 (_nrrdEncodingBzip2_read) returns on a decoding
// error without BZ2_bzReadClose, so every damaged, truncated or short bzip2 payload loses the
// decoder's state (3.7 MB for a stream compressed at level 9, whatever the file's size).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>

namespace prostasim::segmentation {

// Decodes the bzip2 stream that starts at the current position of `file`: the first
// `skip_bytes` decoded bytes are dropped (NRRD's "byte skip" counts decoded bytes for compressed
// encodings), the next `size` go to `out`. Returns what is wrong with the stream, in words for a
// user (damaged, truncated, not bzip2, shorter than `size`), or nullopt when `out` is full.
std::optional<std::string> read_bzip2_stream(std::FILE* file, std::int64_t skip_bytes, char* out,
                                             std::size_t size);

}  // namespace prostasim::segmentation
