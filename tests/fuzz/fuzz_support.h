// Shared by the libFuzzer targets: the readers under test take paths, so each input is written
// to files in one private directory per process first.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

namespace svbrdf::fuzz {

// A fresh directory for this process (removed and recreated on each call).
inline std::filesystem::path ScratchDir(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("svbrdf_fuzz_" + name + "_" + std::to_string(::getpid()));
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  std::filesystem::create_directories(dir, ec);
  return dir;
}

inline void WriteFile(const std::filesystem::path& path, std::string_view data) {
  std::ofstream(path, std::ios::binary)
      .write(data.data(), static_cast<std::streamsize>(data.size()));
}

// Splits `data` at each occurrence of `separator` into at most `parts` pieces (the last one takes
// the rest), so that one input can fill several files.
inline std::vector<std::string_view> Split(const uint8_t* data, size_t size,
                                           std::string_view separator, size_t parts) {
  std::string_view rest(reinterpret_cast<const char*>(data), size);
  std::vector<std::string_view> out;
  while (out.size() + 1 < parts) {
    const size_t at = rest.find(separator);
    if (at == std::string_view::npos) break;
    out.push_back(rest.substr(0, at));
    rest.remove_prefix(at + separator.size());
  }
  out.push_back(rest);
  while (out.size() < parts) out.emplace_back();
  return out;
}

}  // namespace svbrdf::fuzz
