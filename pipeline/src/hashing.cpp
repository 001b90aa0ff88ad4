#include "prostasim/pipeline/hashing.hpp"

#include <openssl/evp.h>

#include <fstream>
#include <memory>
#include <vector>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::pipeline {
namespace {
struct DigestContext {
  DigestContext() : context(EVP_MD_CTX_new()) {
    PROSTASIM_CHECK(context && EVP_DigestInit_ex(context, EVP_sha256(), nullptr) == 1,
                    InternalError, "cannot initialise SHA-256");
  }
  ~DigestContext() { EVP_MD_CTX_free(context); }
  void update(const void* data, size_t size) { EVP_DigestUpdate(context, data, size); }
  std::string hex() {
    unsigned char digest[EVP_MAX_MD_SIZE];
    unsigned int length = 0;
    EVP_DigestFinal_ex(context, digest, &length);
    std::string out;
    for (unsigned i = 0; i < length; ++i) out += fmt::format("{:02x}", digest[i]);
    return out;
  }
  EVP_MD_CTX* context;
};
}  // namespace

std::string sha256_hex(const std::string& bytes) {
  DigestContext digest;
  digest.update(bytes.data(), bytes.size());
  return digest.hex();
}

std::string sha256_file_hex(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  PROSTASIM_CHECK(in.good(), InputError, fmt::format("{}: cannot open file", path.string()));
  DigestContext digest;
  std::vector<char> buffer(1 << 20);
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    digest.update(buffer.data(), static_cast<size_t>(in.gcount()));
  }
  return digest.hex();
}

}  // namespace prostasim::pipeline
