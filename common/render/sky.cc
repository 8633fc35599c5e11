#include "common/render/sky.h"

#include <Eigen/Core>
#include <cmath>
#include <numbers>

#include "common/brdf/brdf.h"

namespace svbrdf::common {

FloatImage MakeProceduralSky(int width, int height) {
  constexpr double kRadPerDeg = std::numbers::pi / 180.0;
  FloatImage sky = FloatImage::Filled(width, height, 3, 0.f);
  const double sun_elev = 40.0 * kRadPerDeg, sun_az = 30.0 * kRadPerDeg;
  const Eigen::Vector3d sun(std::cos(sun_elev) * std::cos(sun_az),
                            std::cos(sun_elev) * std::sin(sun_az), std::sin(sun_elev));
  const Rgb zenith(0.25, 0.45, 0.9), horizon(0.9, 0.9, 0.95), ground(0.2, 0.18, 0.16);
  const Rgb sun_radiance(40, 38, 34);
  const double cos_sun_radius = std::cos(6.0 * kRadPerDeg);
  int best_x = 0, best_y = 0;
  double best_cos = -2;
  for (int y = 0; y < height; ++y) {
    const double theta = (y + 0.5) / height * std::numbers::pi;
    for (int x = 0; x < width; ++x) {
      const double phi = -std::numbers::pi + (x + 0.5) / width * 2 * std::numbers::pi;
      const Eigen::Vector3d d(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                              std::cos(theta));
      Rgb c = ground;
      if (d.z() > 0) {
        const double t = std::sqrt(d.z());
        c = (1 - t) * horizon + t * zenith;
      }
      const double cos_sun = d.dot(sun);
      if (cos_sun > cos_sun_radius) c = sun_radiance;
      if (cos_sun > best_cos) {
        best_cos = cos_sun;
        best_x = x;
        best_y = y;
      }
      for (int k = 0; k < 3; ++k) sky.at(x, y, k) = static_cast<float>(c[k]);
    }
  }
  // The texel nearest the sun is lit whatever the resolution.
  for (int k = 0; k < 3; ++k) sky.at(best_x, best_y, k) = static_cast<float>(sun_radiance[k]);
  return sky;
}

}  // namespace svbrdf::common
