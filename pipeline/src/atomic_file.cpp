#include "prostasim/pipeline/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim {
namespace fs = std::filesystem;

namespace {
fs::path make_temp_path(const fs::path& target) {
  static std::atomic<unsigned> counter{0};
  const std::string name = fmt::format(".{}.tmp.{}.{}", target.filename().string(),
                                       static_cast<long>(::getpid()), counter++);
  return target.parent_path() / name;
}

void fsync_path(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}
}  // namespace

AtomicFile::AtomicFile(fs::path target) : target_(std::move(target)) {
  if (target_.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(target_.parent_path(), ec);
    PROSTASIM_CHECK(!ec, InternalError,
                    fmt::format("cannot create folder {}: {}", target_.parent_path().string(),
                                ec.message()));
  }
  temp_path_ = make_temp_path(target_);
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
  fsync_path(temp_path_);
  std::error_code ec;
  fs::rename(temp_path_, target_, ec);
  PROSTASIM_CHECK(!ec, InternalError,
                  fmt::format("cannot move {} into place: {}", target_.string(), ec.message()));
  committed_ = true;
}

void write_text_atomic(const fs::path& target, const std::string& content) {
  AtomicFile file(target);
  {
    std::ofstream out(file.temp_path(), std::ios::binary);
    out << content;
    out.flush();
    PROSTASIM_CHECK(out.good(), InternalError,
                    fmt::format("cannot write {}", file.temp_path().string()));
  }
  file.commit();
}

void write_json_atomic(const fs::path& target, const nlohmann::json& value) {
  write_text_atomic(target, value.dump(2) + "\n");
}

std::string read_text_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  PROSTASIM_CHECK(in.good(), InputError, fmt::format("{}: cannot open file", path.string()));
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

nlohmann::json read_json_file(const fs::path& path) {
  const std::string text = read_text_file(path);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(fmt::format("{}: not valid JSON ({})", path.string(), e.what()));
  }
}

}  // namespace prostasim
