#include "prostasim/pipeline/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::pipeline {
namespace fs = std::filesystem;

namespace {
fs::path make_temp_path(const fs::path& target, const std::string& kept_suffix) {
  static std::atomic<unsigned> counter{0};
  const std::string name = fmt::format(".{}.tmp.{}.{}{}", target.filename().string(),
                                       static_cast<long>(::getpid()), counter++, kept_suffix);
  return target.parent_path() / name;
}

[[noreturn]] void fail(const std::string& what, const fs::path& path, int error_number) {
  throw InternalError(fmt::format("cannot {} {}: {}", what, path.string(),
                                  std::strerror(error_number)));
}

void fsync_file(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail("open", path, errno);
  if (::fsync(fd) != 0) {
    const int error_number = errno;
    ::close(fd);
    fail("flush to disk", path, error_number);
  }
  if (::close(fd) != 0) fail("close", path, errno);
}

// The rename is durable only once the folder's entry is on disk. Some file systems refuse fsync
// on a folder (EINVAL); that is not a failed write.
void fsync_folder(const fs::path& folder) {
  const int fd = ::open(folder.empty() ? "." : folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  const int result = ::fsync(fd);
  const int error_number = errno;
  ::close(fd);
  if (result != 0 && error_number != EINVAL && error_number != EROFS) {
    fail("flush to disk the folder", folder, error_number);
  }
}
}  // namespace

AtomicFile::AtomicFile(fs::path target, std::string kept_suffix) : target_(std::move(target)) {
  if (target_.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(target_.parent_path(), ec);
    PROSTASIM_CHECK(!ec, InternalError,
                    fmt::format("cannot create folder {}: {}", target_.parent_path().string(),
                                ec.message()));
  }
  temp_path_ = make_temp_path(target_, kept_suffix);
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(temp_path_, ec);
  }
}

void AtomicFile::commit() {
  PROSTASIM_CHECK(fs::exists(temp_path_), InternalError,
                  fmt::format("nothing was written for {}", target_.string()));
  fsync_file(temp_path_);
  if (::rename(temp_path_.c_str(), target_.c_str()) != 0) fail("move into place", target_, errno);
  committed_ = true;
  fsync_folder(target_.parent_path());
}

void write_file_checked(const fs::path& path, std::string_view content) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail("create", path, errno);
  const char* data = content.data();
  std::size_t left = content.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, data, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int error_number = n < 0 ? errno : ENOSPC;
      ::close(fd);
      fail("write", path, error_number);
    }
    data += n;
    left -= static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) {
    const int error_number = errno;
    ::close(fd);
    fail("flush to disk", path, error_number);
  }
  if (::close(fd) != 0) fail("close", path, errno);
}

void write_text_atomic(const fs::path& target, std::string_view content) {
  AtomicFile file(target);
  write_file_checked(file.temp_path(), content);
  file.commit();
}

void write_json_atomic(const fs::path& target, const nlohmann::json& value) {
  write_text_atomic(target, value.dump(2) + "\n");
}

std::string read_text_file(const fs::path& path) {
  std::error_code ec;
  PROSTASIM_CHECK(!fs::is_directory(path, ec), InputError,
                  fmt::format("{}: is a folder, not a file", path.string()));
  std::ifstream in(path, std::ios::binary);
  PROSTASIM_CHECK(in.good(), InputError, fmt::format("{}: cannot open file", path.string()));
  std::ostringstream buffer;
  buffer << in.rdbuf();
  PROSTASIM_CHECK(!in.bad(), InputError, fmt::format("{}: cannot read file", path.string()));
  return buffer.str();
}

nlohmann::json read_json_file(const fs::path& path) {
  const std::string text = read_text_file(path);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    // parse_error, and out_of_range for numbers beyond double ("1e999"), found by fuzzing.
    throw InputError(fmt::format("{}: not valid JSON ({})", path.string(), e.what()));
  }
}

}  // namespace prostasim::pipeline
