// Test support: deterministic pseudo-random payloads (xorshift32), so that uploads and blobs in
// tests have content that differs per seed and is the same on every run. Header-only.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace svbrdf::server::test_support {

// `n` bytes from a xorshift32 stream seeded by `seed`.
inline std::string RandomBytes(size_t n, int seed) {
  std::string data(n, '\0');
  uint32_t x = 2463534242u + static_cast<uint32_t>(seed);
  for (char& c : data) {
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    c = static_cast<char>(x);
  }
  return data;
}

}  // namespace svbrdf::server::test_support
