#pragma once
// A 16 KiB tmpfs for "the disk is full" tests: mounted in a fresh folder, unmounted by the
// destructor. Mounting needs CAP_SYS_ADMIN (root, or a container that allows it); where it is
// refused, available() is false and why() says so, and the test skips with that message.
#include <sys/mount.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>

namespace prostasim::testing {

class TinyTmpfs {
 public:
  explicit TinyTmpfs(const std::string& name, const char* size = "16k") {
    path_ = std::filesystem::temp_directory_path() /
            ("prostasim_tmpfs_" + name + "_" + std::to_string(::getpid()));
    std::error_code ec;
    std::filesystem::create_directories(path_, ec);
    const std::string options = std::string("size=") + size + ",mode=0755";
    if (::mount("tmpfs", path_.c_str(), "tmpfs", 0, options.c_str()) == 0) {
      mounted_ = true;
    } else {
      why_ = std::string("cannot mount a tmpfs to fill (") + std::strerror(errno) +
             "); run as root or in a container that allows mount to test full disks";
    }
  }
  ~TinyTmpfs() {
    if (mounted_) ::umount2(path_.c_str(), MNT_DETACH);
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TinyTmpfs(const TinyTmpfs&) = delete;
  TinyTmpfs& operator=(const TinyTmpfs&) = delete;

  bool available() const { return mounted_; }
  const std::string& why() const { return why_; }
  const std::filesystem::path& path() const { return path_; }
  // Names in the folder (a failed write must leave none of its own behind).
  std::string listing() const {
    std::string names;
    for (const auto& entry : std::filesystem::directory_iterator(path_))
      names += entry.path().filename().string() + " ";
    return names;
  }

 private:
  std::filesystem::path path_;
  bool mounted_ = false;
  std::string why_;
};

}  // namespace prostasim::testing
