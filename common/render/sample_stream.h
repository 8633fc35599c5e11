// The renderers' per-pixel random streams: splitmix64, seeded from the render seed and the
// pixel, so that every renderer (common/render, the simulator's room) draws the same samples
// for the same pixel and seed.
#pragma once

#include <cstdint>

namespace svbrdf::common {

// splitmix64: small, fast, good enough for per-pixel sample streams.
inline uint64_t NextRandom(uint64_t* state) {
  uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// Uniform in [0, 1).
inline double Uniform(uint64_t* state) { return (NextRandom(state) >> 11) * 0x1.0p-53; }

// The stream's start for pixel (x, y) of a render with `seed`.
inline uint64_t PixelSeed(uint64_t seed, int x, int y) {
  uint64_t s = seed * 0x2545f4914f6cdd1dULL + static_cast<uint64_t>(y) * 0x100000001b3ULL +
               static_cast<uint64_t>(x);
  NextRandom(&s);
  return s;
}

}  // namespace svbrdf::common
