#pragma once
// gmsh keeps global state: one session at a time, always finalised (also when an error escapes).
#include <mutex>
#include <string>

namespace prostasim::meshing::detail {

class GmshSession {
 public:
  GmshSession();
  ~GmshSession();
  GmshSession(const GmshSession&) = delete;
  GmshSession& operator=(const GmshSession&) = delete;
  // gmsh's last logged error, or "" (gmsh reports many problems only through its logger).
  static std::string last_error();

 private:
  std::unique_lock<std::mutex> lock_;
};

}  // namespace prostasim::meshing::detail
