#pragma once
// C libraries (nifticlib) print their own "** ERROR" lines to stderr whatever their debug level.
// While a CapturedStderr lives, file descriptor 2 goes to an in-memory file; text() returns what
// was printed, so our error message can say it once, naming the file. Single-threaded use only:
// another thread's stderr output during the capture is captured too.
#include <string>

namespace prostasim::segmentation::detail {

class CapturedStderr {
 public:
  CapturedStderr();
  ~CapturedStderr();  // restores stderr
  CapturedStderr(const CapturedStderr&) = delete;
  CapturedStderr& operator=(const CapturedStderr&) = delete;

  // What was printed so far, on one line ("; " between lines, "** ERROR" prefixes dropped).
  std::string text();

 private:
  int saved_fd_ = -1;
  int capture_fd_ = -1;
};

}  // namespace prostasim::segmentation::detail
