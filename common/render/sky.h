// The procedural sky that both the evaluator (svbrdf-eval's environment PSNR) and the export's
// renders/ light objects with, so that their sky images compare.
#pragma once

#include "common/image/float_image.h"

namespace svbrdf::common {

// Text description of MakeProceduralSky's map, as reports print it ("environment").
inline constexpr char kProceduralSkyDescription[] =
    "procedural sky, equirectangular, +z up: blue-to-pale gradient above the horizon, dim grey "
    "ground below, sun of radius 6 deg and radiance (40, 38, 34) at elevation 40 deg, azimuth "
    "30 deg";

// An equirectangular width x height x 3 map in EnvironmentMap's convention (+z up, row 0 at
// theta = 0, columns over phi from -pi to pi), linear radiance: above the horizon a gradient from
// a pale horizon (0.9, 0.9, 0.95) to a blue zenith (0.25, 0.45, 0.9) in sqrt(cos theta), below it
// a dim ground (0.2, 0.18, 0.16), and a sun disc of radius 6 degrees and radiance (40, 38, 34)
// centred at elevation 40 and azimuth 30 degrees. The texel whose centre is nearest the sun is
// always sun-lit, so that even a coarse map has a sun. Texels are sampled at their centres, so
// the result is deterministic for a size. width, height >= 1 (EnvironmentMap needs >= 2 x 1).
FloatImage MakeProceduralSky(int width, int height);

}  // namespace svbrdf::common
