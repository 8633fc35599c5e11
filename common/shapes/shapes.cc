#include "common/shapes/shapes.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <random>
#include <utility>

namespace svbrdf::common {
namespace {

// Unit icosphere (vertices on the unit sphere).
Mesh UnitIcosphere(int subdivisions) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  Mesh m;
  for (const auto& p : std::vector<Eigen::Vector3d>{{-1, t, 0},
                                                    {1, t, 0},
                                                    {-1, -t, 0},
                                                    {1, -t, 0},
                                                    {0, -1, t},
                                                    {0, 1, t},
                                                    {0, -1, -t},
                                                    {0, 1, -t},
                                                    {t, 0, -1},
                                                    {t, 0, 1},
                                                    {-t, 0, -1},
                                                    {-t, 0, 1}}) {
    m.positions.push_back(p.normalized());
  }
  m.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                 {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                 {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                 {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> midpoint;
    const auto mid = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      m.positions.push_back((m.positions[a] + m.positions[b]).normalized());
      const int id = static_cast<int>(m.positions.size()) - 1;
      midpoint.emplace(key, id);
      return id;
    };
    std::vector<Eigen::Vector3i> next;
    next.reserve(m.triangles.size() * 4);
    for (const Eigen::Vector3i& tri : m.triangles) {
      const int ab = mid(tri[0], tri[1]), bc = mid(tri[1], tri[2]), ca = mid(tri[2], tri[0]);
      next.emplace_back(tri[0], ab, ca);
      next.emplace_back(tri[1], bc, ab);
      next.emplace_back(tri[2], ca, bc);
      next.emplace_back(ab, bc, ca);
    }
    m.triangles = std::move(next);
  }
  return m;
}

// Applies a radial displacement r(d) to a unit icosphere; normals from the faces.
template <typename RadiusFn>
Mesh RadialShape(int subdivisions, RadiusFn&& radius) {
  Mesh m = UnitIcosphere(subdivisions);
  for (Eigen::Vector3d& p : m.positions) p = radius(p) * p;
  m.normals = ComputeVertexNormals(m);
  return m;
}

double SignedPow(double x, double e) { return std::copysign(std::pow(std::abs(x), e), x); }

}  // namespace

Mesh MakeIcosphere(double radius_m, int subdivisions) {
  Mesh m = UnitIcosphere(subdivisions);
  m.normals = m.positions;
  for (Eigen::Vector3d& p : m.positions) p *= radius_m;
  return m;
}

Mesh MakeSuperellipsoid(const Eigen::Vector3d& radii_m, double exponent, int subdivisions) {
  Mesh m = UnitIcosphere(subdivisions);
  // Map each unit direction through the signed-power map, which turns the sphere into the
  // superellipsoid surface (smooth for exponent > 0) while keeping the triangulation.
  for (Eigen::Vector3d& p : m.positions) {
    p = Eigen::Vector3d(radii_m.x() * SignedPow(p.x(), exponent),
                        radii_m.y() * SignedPow(p.y(), exponent),
                        radii_m.z() * SignedPow(p.z(), exponent));
  }
  m.normals = ComputeVertexNormals(m);
  return m;
}

Mesh MakeBlob(double radius_m, const std::vector<Bump>& bumps, int subdivisions) {
  return RadialShape(subdivisions, [&](const Eigen::Vector3d& d) {
    double r = 1.0;
    for (const Bump& b : bumps) {
      const double angle = std::acos(std::clamp(d.dot(b.direction), -1.0, 1.0));
      r += b.height * std::exp(-0.5 * (angle / b.width_rad) * (angle / b.width_rad));
    }
    return radius_m * std::max(r, 0.2);
  });
}

std::vector<Bump> RandomBumps(unsigned seed, int octaves, int count_per_octave,
                              double base_width_rad, double base_height) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> sign(-1, 1);
  std::vector<Bump> bumps;
  for (int o = 0; o < octaves; ++o) {
    for (int k = 0; k < count_per_octave; ++k) {
      Bump b;
      b.direction = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
      b.width_rad = base_width_rad / std::pow(2.0, o);
      b.height = base_height / std::pow(2.5, o) * (sign(rng) > -0.3 ? 1 : -1);
      bumps.push_back(b);
    }
  }
  return bumps;
}

Mesh MakeConcave(double radius_m, int dents, double depth, int subdivisions) {
  // Dent centres on a Fibonacci lattice, so they spread evenly for any count.
  std::vector<Eigen::Vector3d> centres;
  const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
  for (int k = 0; k < dents; ++k) {
    const double z = 1 - 2 * (k + 0.5) / dents;
    const double rxy = std::sqrt(std::max(0.0, 1 - z * z));
    centres.emplace_back(rxy * std::cos(golden * k), rxy * std::sin(golden * k), z);
  }
  const double width = 0.9 / std::sqrt(std::max(dents, 1));
  return RadialShape(subdivisions, [&](const Eigen::Vector3d& d) {
    // Waist: pinch around the equator so its upper and lower halves overhang it.
    double r = 1.0 - 0.25 * std::exp(-0.5 * (d.z() / 0.18) * (d.z() / 0.18));
    for (const Eigen::Vector3d& c : centres) {
      const double angle = std::acos(std::clamp(d.dot(c), -1.0, 1.0));
      // Steep-walled dimple: flat-bottomed profile exp(-(a/w)^4).
      const double x = angle / width;
      r -= depth * std::exp(-x * x * x * x);
    }
    return radius_m * std::max(r, 0.2);
  });
}

}  // namespace svbrdf::common
