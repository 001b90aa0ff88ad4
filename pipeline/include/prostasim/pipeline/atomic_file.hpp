#pragma once
// Outputs are written to a temporary file beside the target and renamed into place on commit,
// so a failed or interrupted stage never leaves a half-written file that looks finished.
// Temporaries are named ".NAME.tmp.PID.N[SUFFIX]": the driver removes leftovers of killed stages
// by that prefix.
#include <filesystem>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace prostasim::pipeline {

class AtomicFile {
 public:
  // kept_suffix ends the temporary's name, for writers that choose the format from the file name
  // (gmsh: ".msh").
  explicit AtomicFile(std::filesystem::path target, std::string kept_suffix = "");
  ~AtomicFile();  // removes the temporary file unless commit() ran
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  // Where to write; a hidden name in the target's folder (same file system, so rename is atomic).
  const std::filesystem::path& temp_path() const { return temp_path_; }
  const std::filesystem::path& target() const { return target_; }
  // Flushes the temporary to disk (fsync), renames it over the target and syncs the folder.
  // Throws InternalError naming the target and the system's reason when any step fails; the
  // temporary is then removed by the destructor.
  void commit();

 private:
  std::filesystem::path target_;
  std::filesystem::path temp_path_;
  bool committed_ = false;
};

// Writes bytes to a file with open/write/fsync/close, checking each (a full disk is an error,
// never a short file). Throws InternalError naming the file and the system's reason.
void write_file_checked(const std::filesystem::path& path, std::string_view content);

void write_text_atomic(const std::filesystem::path& target, std::string_view content);
void write_json_atomic(const std::filesystem::path& target, const nlohmann::json& value);

// Reads a whole file; throws InputError naming the file when it is missing or unreadable.
std::string read_text_file(const std::filesystem::path& path);
nlohmann::json read_json_file(const std::filesystem::path& path);

}  // namespace prostasim::pipeline
