// Procedural meshes for raytrace's tests and benchmark (not part of the library's interface).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <functional>
#include <numbers>

#include "common/mesh/mesh.h"

namespace svbrdf::common::testing {

// A UV sphere centred at `center` (metres): `stacks` rings of latitude (>= 2) times `slices`
// segments of longitude (>= 3), one vertex at each pole, 2 * slices * (stacks - 1) triangles.
// Counter-clockwise seen from outside (outward right-hand-rule normals), no degenerate
// triangles. The radius at polar angle theta (from +z) and azimuth phi is
// radius_fn(theta, phi) in metres; a constant gives a convex polyhedron inscribed in the sphere.
inline Mesh MakeUvSphere(int stacks, int slices, const Eigen::Vector3d& center,
                         const std::function<double(double theta, double phi)>& radius_fn) {
  Mesh mesh;
  auto point = [&](double theta, double phi) {
    const double r = radius_fn(theta, phi);
    return Eigen::Vector3d(center.x() + r * std::sin(theta) * std::cos(phi),
                           center.y() + r * std::sin(theta) * std::sin(phi),
                           center.z() + r * std::cos(theta));
  };
  mesh.positions.push_back(point(0.0, 0.0));  // north pole, index 0
  for (int i = 1; i < stacks; ++i) {
    const double theta = std::numbers::pi * i / stacks;
    for (int j = 0; j < slices; ++j) {
      mesh.positions.push_back(point(theta, 2.0 * std::numbers::pi * j / slices));
    }
  }
  const int south = static_cast<int>(mesh.positions.size());
  mesh.positions.push_back(point(std::numbers::pi, 0.0));
  auto ring = [&](int i, int j) {
    return 1 + (i - 1) * slices + (j % slices);
  };  // i in 1..stacks-1
  for (int j = 0; j < slices; ++j) mesh.triangles.emplace_back(0, ring(1, j), ring(1, j + 1));
  for (int i = 1; i + 1 < stacks; ++i) {
    for (int j = 0; j < slices; ++j) {
      // Down (theta) then east (phi): e_theta x e_phi points outwards.
      mesh.triangles.emplace_back(ring(i, j), ring(i + 1, j), ring(i + 1, j + 1));
      mesh.triangles.emplace_back(ring(i, j), ring(i + 1, j + 1), ring(i, j + 1));
    }
  }
  for (int j = 0; j < slices; ++j) {
    mesh.triangles.emplace_back(ring(stacks - 1, j), south, ring(stacks - 1, j + 1));
  }
  return mesh;
}

inline Mesh MakeUvSphere(int stacks, int slices, const Eigen::Vector3d& center, double radius) {
  return MakeUvSphere(stacks, slices, center, [radius](double, double) { return radius; });
}

}  // namespace svbrdf::common::testing
