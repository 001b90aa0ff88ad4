#include "run_mutex.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <fmt/format.h>

namespace prostasim::driver {

RunMutex::RunMutex(const std::filesystem::path& case_dir, const std::string& what, double wait_s) {
  const std::string path = (case_dir / ".prostasim.run.lock").string();
  // O_CLOEXEC: stages must not inherit the lock, or a stage outliving a killed driver would
  // keep the case locked.
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0)
    throw std::runtime_error(fmt::format("cannot open {}: {}", path, std::strerror(errno)));
  bool locked = ::flock(fd_, LOCK_EX | LOCK_NB) == 0;
  for (double waited_s = 0.0; !locked && waited_s < wait_s; waited_s += 0.05) {
    ::usleep(50000);
    locked = ::flock(fd_, LOCK_EX | LOCK_NB) == 0;
  }
  if (!locked) {
    char holder[256] = {0};
    const ssize_t n = ::pread(fd_, holder, sizeof holder - 1, 0);
    std::string who = n > 0 ? std::string(holder, static_cast<size_t>(n)) : "";
    while (!who.empty() && (who.back() == '\n' || who.back() == ' ')) who.pop_back();
    ::close(fd_);
    fd_ = -1;
    throw CaseBusyError(fmt::format(
        "another prostasim is working on case {} ({}); it holds {}. Wait for it to finish, "
        "or stop it; this driver changed nothing",
        case_dir.string(), who.empty() ? "unknown process" : who, path));
  }
  const std::string me = fmt::format("pid {} running {}\n", static_cast<long>(::getpid()), what);
  if (::ftruncate(fd_, 0) == 0) {
    [[maybe_unused]] const ssize_t written = ::pwrite(fd_, me.data(), me.size(), 0);
  }
}

RunMutex::~RunMutex() {
  if (fd_ >= 0) {
    [[maybe_unused]] const int ignored = ::ftruncate(fd_, 0);
    ::flock(fd_, LOCK_UN);
    ::close(fd_);
  }
}

}  // namespace prostasim::driver
