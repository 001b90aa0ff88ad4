#include "captured_stderr.hpp"

#include <sys/mman.h>
#include <unistd.h>

#include <cstdio>

namespace prostasim::segmentation::detail {

CapturedStderr::CapturedStderr() {
  std::fflush(stderr);
  capture_fd_ = ::memfd_create("prostasim-captured-stderr", MFD_CLOEXEC);
  if (capture_fd_ < 0) return;  // then the library's lines simply reach stderr
  saved_fd_ = ::dup(STDERR_FILENO);
  if (saved_fd_ < 0 || ::dup2(capture_fd_, STDERR_FILENO) < 0) {
    if (saved_fd_ >= 0) ::close(saved_fd_);
    ::close(capture_fd_);
    saved_fd_ = capture_fd_ = -1;
  }
}

CapturedStderr::~CapturedStderr() {
  if (saved_fd_ < 0) return;
  std::fflush(stderr);
  ::dup2(saved_fd_, STDERR_FILENO);
  ::close(saved_fd_);
  ::close(capture_fd_);
}

std::string CapturedStderr::text() {
  if (capture_fd_ < 0) return "";
  std::fflush(stderr);
  std::string raw;
  char buffer[1024];
  off_t offset = 0;
  for (;;) {
    const ssize_t n = ::pread(capture_fd_, buffer, sizeof buffer, offset);
    if (n <= 0) break;
    raw.append(buffer, static_cast<std::size_t>(n));
    offset += n;
    if (raw.size() > 4096) break;  // enough to explain; a library could print without end
  }
  std::string out;
  std::size_t start = 0;
  while (start < raw.size()) {
    std::size_t end = raw.find('\n', start);
    if (end == std::string::npos) end = raw.size();
    std::string line = raw.substr(start, end - start);
    start = end + 1;
    for (const char* prefix : {"** ERROR: ", "** ERROR ", "** WARNING: ", "** "}) {
      const std::string p = prefix;
      if (line.rfind(p, 0) == 0) {
        line.erase(0, p.size());
        break;
      }
    }
    while (!line.empty() && (line.back() == ' ' || line.back() == '\r')) line.pop_back();
    if (line.empty()) continue;
    if (!out.empty()) out += "; ";
    out += line;
  }
  return out;
}

}  // namespace prostasim::segmentation::detail
