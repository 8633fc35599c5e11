// A no-reference blur measure for the check on arrival: how much of a photo's edge contrast
// survives blurring it again. The idea is Crete et al., "The blur effect: perception and
// estimation with a new no-reference perceptual blur metric" (SPIE 2007): a sharp photo loses
// most of its neighbour differences to a 9-tap box filter, a blurred one has little left to lose.
// It is a ratio, so a dark or low-contrast photo scores like a bright one of the same sharpness.
#pragma once

#include "common/image/float_image.h"

namespace svbrdf::worker {

// Longer side (pixels) the measure is taken at: photos are box-shrunk by an integer factor to at
// most this, so that a 24 MP photo whose pixels are softer than its lens (demosaicing, JPEG) is
// judged at the scale SfM and the fit see it, and a phone's and a DSLR's shots score alike.
inline constexpr int kBlurScaleLongerSide = 1024;

// 0 (every edge a step) to 1 (nothing left to blur) of the sRGB-encoded luminance of `image`
// (linear RGB or grey) at kBlurScaleLongerSide, the larger of the horizontal and vertical ratio.
// A photo with no contrast at all (one flat colour) scores 1. Measured (docs/BENCHMARKS.md, "Blur
// on arrival"): sharp photos 0.20-0.43 (the textureless sphere the highest), a Gaussian blur of
// sigma 2 px at the measure's scale 0.61-0.93.
double BlurScore(const common::FloatImage& image);

}  // namespace svbrdf::worker
