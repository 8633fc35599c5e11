#include "worker/ingest/blur.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace svbrdf::worker {
namespace {

constexpr int kBoxTaps = 9;  // Crete et al.'s re-blur filter length

// sRGB-encoded luminance: contrast as the eye (and the JPEG) sees it, so that the dark body of a
// flash photo counts as much as its highlights.
std::vector<float> EncodedLuminance(const common::FloatImage& image) {
  std::vector<float> out(image.NumPixels());
  for (size_t i = 0; i < out.size(); ++i) {
    const float* px = &image.pixels[i * image.channels];
    const float linear = image.channels >= 3 ? common::Luminance(px) : px[0];
    out[i] = common::LinearToSrgb(std::clamp(linear, 0.0f, 1.0f));
  }
  return out;
}

// The blur ratio along one axis: `stride` is 1 for horizontal neighbours, the row length for
// vertical ones; `count` samples along it, `lines` lines across, `line_stride` between lines.
double AxisBlur(const std::vector<float>& lum, int count, int lines, size_t stride,
                size_t line_stride) {
  double total = 0, kept = 0;
  std::vector<double> line(count), blurred(count);
  for (int l = 0; l < lines; ++l) {
    for (int i = 0; i < count; ++i) line[i] = lum[l * line_stride + i * stride];
    // Box filter with the border pixel repeated, through a running sum.
    double sum = 0;
    const int half = kBoxTaps / 2;
    auto at = [&](int i) { return line[std::clamp(i, 0, count - 1)]; };
    for (int i = -half; i <= half; ++i) sum += at(i);
    for (int i = 0; i < count; ++i) {
      blurred[i] = sum / kBoxTaps;
      sum += at(i + half + 1) - at(i - half);
    }
    for (int i = 1; i < count; ++i) {
      const double sharp_step = std::abs(line[i] - line[i - 1]);
      const double blurred_step = std::abs(blurred[i] - blurred[i - 1]);
      total += sharp_step;
      kept += std::max(0.0, sharp_step - blurred_step);
    }
  }
  return total > 0 ? (total - kept) / total : 1.0;
}

}  // namespace

double BlurScore(const common::FloatImage& image) {
  if (image.empty()) return 1.0;
  const int longer = std::max(image.width, image.height);
  const int factor = (longer + kBlurScaleLongerSide - 1) / kBlurScaleLongerSide;
  const common::FloatImage shrunk = common::BoxDownsample(image, factor);
  const std::vector<float> lum = EncodedLuminance(shrunk);
  const int w = shrunk.width, h = shrunk.height;
  const double horizontal = AxisBlur(lum, w, h, 1, static_cast<size_t>(w));
  const double vertical = AxisBlur(lum, h, w, static_cast<size_t>(w), 1);
  return std::max(horizontal, vertical);
}

}  // namespace svbrdf::worker
