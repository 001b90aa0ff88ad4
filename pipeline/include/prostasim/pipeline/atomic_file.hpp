#pragma once
// Outputs are written to a temporary file beside the target and renamed into place on commit,
// so a failed or interrupted stage never leaves a half-written file that looks finished.
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

namespace prostasim {

class AtomicFile {
 public:
  explicit AtomicFile(std::filesystem::path target);
  ~AtomicFile();  // removes the temporary file unless commit() ran
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  // Where to write; a hidden name in the target's folder (same file system, so rename is atomic).
  const std::filesystem::path& temp_path() const { return temp_path_; }
  const std::filesystem::path& target() const { return target_; }
  // Flushes to disk and renames over the target. Throws InternalError when it cannot.
  void commit();

 private:
  std::filesystem::path target_;
  std::filesystem::path temp_path_;
  bool committed_ = false;
};

void write_text_atomic(const std::filesystem::path& target, const std::string& content);
void write_json_atomic(const std::filesystem::path& target, const nlohmann::json& value);

// Reads a whole file; throws InputError naming the file when it is missing or unreadable.
std::string read_text_file(const std::filesystem::path& path);
nlohmann::json read_json_file(const std::filesystem::path& path);

}  // namespace prostasim
