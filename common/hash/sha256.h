// SHA-256 (FIPS 180-4), for content addressing of photos and artifacts and for storing bearer
// tokens hashed. Pure C++, no dependencies; verified against the FIPS 180-4 test vectors.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace svbrdf::common {

// Incremental hasher: Update() any number of times, then Final() once. Not thread-safe.
class Sha256 {
 public:
  using Digest = std::array<uint8_t, 32>;

  Sha256();
  void Update(const void* data, size_t size);
  void Update(std::string_view data) { Update(data.data(), data.size()); }
  // The digest of everything passed to Update(). The hasher must not be used afterwards.
  Digest Final();
  // Final() as 64 lowercase hex digits.
  std::string FinalHex();

 private:
  // Compresses `count` consecutive 64-byte blocks (SHA-NI instructions when the CPU has them).
  void Blocks(const uint8_t* blocks, size_t count);

  std::array<uint32_t, 8> state_;
  std::array<uint8_t, 64> buffer_;
  size_t buffered_ = 0;
  uint64_t total_bytes_ = 0;
};

// 64 lowercase hex digits of the SHA-256 of `data`.
std::string Sha256Hex(std::string_view data);

// True when this CPU's SHA extensions (SHA-NI) are used.
bool Sha256UsesShaNi();
// Tests only (not thread-safe): false forces the portable code, true restores SHA-NI if present.
void Sha256UseShaNiForTesting(bool enabled);

// Lowercase hex of `digest`.
std::string ToHex(const Sha256::Digest& digest);

// True when `hex` is 64 lowercase hex digits (the form every API and store uses).
bool IsSha256Hex(std::string_view hex);

}  // namespace svbrdf::common
