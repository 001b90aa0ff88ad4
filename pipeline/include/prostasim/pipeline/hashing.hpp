#pragma once
// Content hashes (SHA-256, hex) for lock files and provenance records.
#include <filesystem>
#include <string>

namespace prostasim::pipeline {

std::string sha256_hex(const std::string& bytes);
// Throws InputError naming the file when it cannot be read.
std::string sha256_file_hex(const std::filesystem::path& path);

}  // namespace prostasim::pipeline
