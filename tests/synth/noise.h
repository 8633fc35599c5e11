// Deterministic procedural noise for the simulator's textures (object weights, room surfaces):
// a lattice hash, smooth value noise and its fBm. Pure functions of position and salt, so a
// scene and seed always give the same textures on any thread.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>

namespace svbrdf::synth {

// Deterministic lattice hash -> [-1, 1].
inline double LatticeValue(int64_t x, int64_t y, int64_t z, uint64_t salt) {
  uint64_t h = static_cast<uint64_t>(x) * 0x9E3779B185EBCA87ULL ^
               static_cast<uint64_t>(y) * 0xC2B2AE3D27D4EB4FULL ^
               static_cast<uint64_t>(z) * 0x165667B19E3779F9ULL ^ salt * 0x27D4EB2F165667C5ULL;
  h ^= h >> 29;
  h *= 0xBF58476D1CE4E5B9ULL;
  h ^= h >> 32;
  return (h >> 11) * 0x1.0p-53 * 2.0 - 1.0;
}

// Smooth 3D value noise in [-1, 1] with unit lattice spacing.
inline double ValueNoise(const Eigen::Vector3d& p, uint64_t salt) {
  const Eigen::Vector3d f = p.array().floor();
  const Eigen::Vector3d t = p - f;
  const Eigen::Vector3d s = t.array() * t.array() * (3.0 - 2.0 * t.array());  // smoothstep
  const int64_t x = static_cast<int64_t>(f.x()), y = static_cast<int64_t>(f.y()),
                z = static_cast<int64_t>(f.z());
  double v = 0;
  for (int dz = 0; dz < 2; ++dz) {
    for (int dy = 0; dy < 2; ++dy) {
      for (int dx = 0; dx < 2; ++dx) {
        const double w =
            (dx ? s.x() : 1 - s.x()) * (dy ? s.y() : 1 - s.y()) * (dz ? s.z() : 1 - s.z());
        v += w * LatticeValue(x + dx, y + dy, z + dz, salt);
      }
    }
  }
  return v;
}

inline double Fbm(const Eigen::Vector3d& p, uint64_t salt, int octaves) {
  double v = 0, amp = 1, norm = 0;
  for (int o = 0; o < octaves; ++o) {
    v += amp * ValueNoise(p * std::pow(2.0, o), salt + 131 * o);
    norm += amp;
    amp *= 0.5;
  }
  return v / norm;
}

}  // namespace svbrdf::synth
