// Procedural closed surfaces for the capture simulator and for tests. Every shape is a
// deformed icosphere: a watertight, counter-clockwise (outward) triangle mesh centred at the
// origin with analytic vertex normals where the shape has them (else area-weighted ones).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "common/mesh/mesh.h"

namespace svbrdf::common {

// Unit-direction icosphere: 20 * 4^subdivisions triangles, vertices exactly on the sphere.
Mesh MakeIcosphere(double radius_m, int subdivisions);

// |x/a|^(2/e) + |y/b|^(2/e) + |z/c|^(2/e) = 1 style superellipsoid (radii in metres, one
// exponent e: 1 = ellipsoid, < 1 boxier, > 1 pinched).
Mesh MakeSuperellipsoid(const Eigen::Vector3d& radii_m, double exponent, int subdivisions);

// A bump at `direction` (unit) with angular width `width_rad` and relative height `height`
// (fraction of the radius, negative for a dent).
struct Bump {
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  double width_rad = 0.3;
  double height = 0.1;
};

// A sphere of `radius_m` displaced radially by Gaussian bumps: r(d) = R (1 + sum h_k g_k(d)).
Mesh MakeBlob(double radius_m, const std::vector<Bump>& bumps, int subdivisions);

// Bumps at several scales from a seed: `count` per octave, widths halving and heights
// shrinking per octave (for a "blob with bumps at several scales").
std::vector<Bump> RandomBumps(unsigned seed, int octaves, int count_per_octave,
                              double base_width_rad, double base_height);

// A shape whose concavities shadow themselves: a sphere with `dents` deep, narrow dimples
// (relative depth `depth`) spread over it, plus a waist around the equator.
Mesh MakeConcave(double radius_m, int dents, double depth, int subdivisions);

}  // namespace svbrdf::common
