// The pixel container shared by image I/O, rendering and the pipeline, and the operations on it
// that need no codec. This header does not include OpenImageIO; common/image/image_io.h reads
// and writes files.
//
// Pixel coordinates follow COLMAP (common/camera/camera.h): pixel (x, y) covers
// [x, x+1) x [y, y+1), so its centre is (x + 0.5, y + 0.5); +x right, +y down, row 0 on top.
#pragma once

#include <cstddef>
#include <type_traits>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace svbrdf::common {

// A float image, row-major with interleaved channels: pixels[(y * width + x) * channels + c].
// Values are linear radiometry (not sRGB-encoded) unless a caller says otherwise; there is no
// clamping, so HDR values > 1 and (e.g. after subtraction) negative values are kept.
struct FloatImage {
  int width = 0;     // pixels
  int height = 0;    // pixels
  int channels = 3;  // 3 = RGB; 1 = grey; 4 = RGBA (straight alpha, never sRGB-encoded)
  std::vector<float> pixels;

  // A width x height image with every value set to `value`.
  static FloatImage Filled(int width, int height, int channels, float value = 0.0f);

  size_t Index(int x, int y, int c) const {
    return (static_cast<size_t>(y) * width + x) * channels + c;
  }
  // No bounds check: 0 <= x < width, 0 <= y < height, 0 <= c < channels is the caller's job.
  float& at(int x, int y, int c) { return pixels[Index(x, y, c)]; }
  float at(int x, int y, int c) const { return pixels[Index(x, y, c)]; }

  bool empty() const { return width == 0 || height == 0; }
  size_t NumPixels() const { return static_cast<size_t>(width) * height; }

  // OK when width, height >= 0, channels >= 1 and pixels.size() == width * height * channels.
  absl::Status Validate() const;
};

// The sRGB transfer function of IEC 61966-2-1, exactly:
//   linear = encoded / 12.92                        for encoded <= 0.04045
//          = ((encoded + 0.055) / 1.055) ^ 2.4      otherwise
// and its inverse (threshold 0.0031308 on the linear side). Values above 1 follow the same power
// law; negative values are mirrored (f(-x) = -f(x)), as in extended sRGB. No clamping.
float SrgbToLinear(float encoded);
float LinearToSrgb(float linear);

// Relative luminance Y of a linear RGB colour in sRGB / Rec. 709 primaries (ITU-R BT.709 weights
// 0.2126, 0.7152, 0.0722). `rgb` is anything indexable by 0, 1, 2 (float[3], Eigen::Array3d, an
// Eigen expression); the sum is taken in its element type, so a float colour is weighed in float.
template <typename Color>
constexpr auto Luminance(const Color& rgb) {
  using T = std::remove_cvref_t<decltype(rgb[0])>;
  return T(0.2126) * rgb[0] + T(0.7152) * rgb[1] + T(0.0722) * rgb[2];
}

// The width x height rectangle whose top-left pixel is (x0, y0). Fails if the rectangle is empty
// or not inside the image.
absl::StatusOr<FloatImage> Crop(const FloatImage& image, int x0, int y0, int width, int height);

// Averages factor x factor blocks (factor >= 1); the output is ceil(width / factor) x
// ceil(height / factor), and blocks cut by the right/bottom border average the pixels they hold.
// Pixel (i, j) of the result covers the same area as the block, so a point at input coordinates p
// lands at p / factor.
FloatImage BoxDownsample(const FloatImage& image, int factor);

// Resamples to width x height (both >= 1) so that the image's extent maps onto the new extent.
// Per axis: shrinking averages the input area each output pixel covers (box filter with
// fractional coverage, so no aliasing from skipped pixels); enlarging interpolates linearly
// between pixel centres, clamping at the border.
FloatImage Resize(const FloatImage& image, int width, int height);

// Bilinear interpolation at continuous pixel coordinates (x, y) in the convention above, so the
// output of Camera::ImageFromCam can be passed as is. Writes `image.channels` values to `out`.
// Returns false, writing nothing, outside the image extent [0, width] x [0, height]; between the
// extent and the outermost pixel centres the border pixels are extended.
bool SampleBilinear(const FloatImage& image, double x, double y, float* out);

// A lens's vignetting: a pixel at distance r from the image centre records
// 1 - vignetting * (r / r_corner)^2 of its light, r_corner half the image's diagonal (the
// simulator's model; radially symmetric, so it holds for portrait frames turned upright).
// `x`, `y` are continuous pixel coordinates (pixel centres at i + 0.5).
double VignetteFactor(double vignetting, int width, int height, double x, double y);
// Divides every pixel by its VignetteFactor: the photo as a lens without vignetting records it.
void RemoveVignetting(double vignetting, FloatImage* image);

// Turns stored pixels into the upright image that EXIF tag Orientation (0x0112) asks viewers to
// show: 1 identity, 2 mirror left-right, 3 rotate 180, 4 mirror top-bottom, 5 transpose,
// 6 rotate 90 degrees clockwise, 7 transverse, 8 rotate 90 degrees counter-clockwise. Values 5-8
// swap width and height. Other values fail with InvalidArgument.
absl::StatusOr<FloatImage> ApplyOrientation(const FloatImage& image, int exif_orientation);

}  // namespace svbrdf::common
