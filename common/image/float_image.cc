#include "common/image/float_image.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace svbrdf::common {
namespace {

// One output sample along an axis: the weighted input indices it reads.
struct Tap {
  int index;
  float weight;
};

// Per output index, the input taps for resampling an axis of `in_size` pixels to `out_size`.
std::vector<std::vector<Tap>> AxisTaps(int in_size, int out_size) {
  std::vector<std::vector<Tap>> taps(out_size);
  const double scale = static_cast<double>(in_size) / out_size;  // input pixels per output pixel
  for (int o = 0; o < out_size; ++o) {
    if (scale > 1.0) {
      // Box: the input interval [o * scale, (o + 1) * scale), weighted by overlap.
      const double begin = o * scale;
      const double end = std::min<double>(in_size, (o + 1) * scale);
      for (int i = static_cast<int>(std::floor(begin)); i < end && i < in_size; ++i) {
        const double overlap = std::min<double>(end, i + 1) - std::max<double>(begin, i);
        if (overlap > 0.0) taps[o].push_back({i, static_cast<float>(overlap / scale)});
      }
    } else {
      // Linear between pixel centres: output centre (o + 0.5) sits at input (o + 0.5) * scale.
      const double centre = (o + 0.5) * scale - 0.5;
      const int i0 = static_cast<int>(std::floor(centre));
      const double t = centre - i0;
      const int a = std::clamp(i0, 0, in_size - 1);
      const int b = std::clamp(i0 + 1, 0, in_size - 1);
      if (a == b || t == 0.0) {
        taps[o].push_back({a, 1.0f});
      } else {
        taps[o].push_back({a, static_cast<float>(1.0 - t)});
        taps[o].push_back({b, static_cast<float>(t)});
      }
    }
  }
  return taps;
}

}  // namespace

FloatImage FloatImage::Filled(int width, int height, int channels, float value) {
  FloatImage image;
  image.width = width;
  image.height = height;
  image.channels = channels;
  image.pixels.assign(static_cast<size_t>(width) * height * channels, value);
  return image;
}

absl::Status FloatImage::Validate() const {
  if (width < 0 || height < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("image width and height must be >= 0, got width=", width, " height=", height));
  }
  if (channels < 1) {
    return absl::InvalidArgumentError(absl::StrCat("image channels must be >= 1, got ", channels));
  }
  const size_t expected = static_cast<size_t>(width) * height * channels;
  if (pixels.size() != expected) {
    return absl::InvalidArgumentError(absl::StrCat(
        "image pixels holds ", pixels.size(), " values but width x height x channels = ", width,
        " x ", height, " x ", channels, " = ", expected));
  }
  return absl::OkStatus();
}

float SrgbToLinear(float encoded) {
  if (encoded < 0.0f) return -SrgbToLinear(-encoded);
  if (encoded <= 0.04045f) return encoded / 12.92f;
  return static_cast<float>(std::pow((encoded + 0.055) / 1.055, 2.4));
}

float LinearToSrgb(float linear) {
  if (linear < 0.0f) return -LinearToSrgb(-linear);
  if (linear <= 0.0031308f) return linear * 12.92f;
  return static_cast<float>(1.055 * std::pow(static_cast<double>(linear), 1.0 / 2.4) - 0.055);
}

absl::StatusOr<FloatImage> Crop(const FloatImage& image, int x0, int y0, int width, int height) {
  if (width <= 0 || height <= 0 || x0 < 0 || y0 < 0 || x0 + width > image.width ||
      y0 + height > image.height) {
    return absl::InvalidArgumentError(
        absl::StrCat("crop rectangle x0=", x0, " y0=", y0, " width=", width, " height=", height,
                     " is empty or not inside the ", image.width, " x ", image.height, " image"));
  }
  FloatImage out = FloatImage::Filled(width, height, image.channels);
  const size_t row_values = static_cast<size_t>(width) * image.channels;
  for (int y = 0; y < height; ++y) {
    std::copy_n(image.pixels.begin() + image.Index(x0, y0 + y, 0), row_values,
                out.pixels.begin() + out.Index(0, y, 0));
  }
  return out;
}

FloatImage BoxDownsample(const FloatImage& image, int factor) {
  factor = std::max(factor, 1);
  const int out_width = (image.width + factor - 1) / factor;
  const int out_height = (image.height + factor - 1) / factor;
  FloatImage out = FloatImage::Filled(out_width, out_height, image.channels);
  std::vector<double> sum(image.channels);
  for (int oy = 0; oy < out_height; ++oy) {
    for (int ox = 0; ox < out_width; ++ox) {
      std::fill(sum.begin(), sum.end(), 0.0);
      const int x_end = std::min(image.width, (ox + 1) * factor);
      const int y_end = std::min(image.height, (oy + 1) * factor);
      for (int y = oy * factor; y < y_end; ++y) {
        for (int x = ox * factor; x < x_end; ++x) {
          for (int c = 0; c < image.channels; ++c) sum[c] += image.at(x, y, c);
        }
      }
      const double count = static_cast<double>(x_end - ox * factor) * (y_end - oy * factor);
      for (int c = 0; c < image.channels; ++c) {
        out.at(ox, oy, c) = static_cast<float>(sum[c] / count);
      }
    }
  }
  return out;
}

FloatImage Resize(const FloatImage& image, int width, int height) {
  width = std::max(width, 1);
  height = std::max(height, 1);
  if (image.empty()) return FloatImage::Filled(width, height, image.channels);
  const int channels = image.channels;
  // Horizontal pass into image.height x width, then vertical into height x width.
  const std::vector<std::vector<Tap>> x_taps = AxisTaps(image.width, width);
  FloatImage rows = FloatImage::Filled(width, image.height, channels);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < width; ++x) {
      for (const Tap& tap : x_taps[x]) {
        for (int c = 0; c < channels; ++c)
          rows.at(x, y, c) += tap.weight * image.at(tap.index, y, c);
      }
    }
  }
  const std::vector<std::vector<Tap>> y_taps = AxisTaps(image.height, height);
  FloatImage out = FloatImage::Filled(width, height, channels);
  for (int y = 0; y < height; ++y) {
    for (const Tap& tap : y_taps[y]) {
      for (int x = 0; x < width; ++x) {
        for (int c = 0; c < channels; ++c) out.at(x, y, c) += tap.weight * rows.at(x, tap.index, c);
      }
    }
  }
  return out;
}

bool SampleBilinear(const FloatImage& image, double x, double y, float* out) {
  if (image.empty() || !(x >= 0.0 && x <= image.width && y >= 0.0 && y <= image.height)) {
    return false;
  }
  // Continuous coordinates of pixel centres are i + 0.5.
  const double fx = x - 0.5;
  const double fy = y - 0.5;
  const int x0 = static_cast<int>(std::floor(fx));
  const int y0 = static_cast<int>(std::floor(fy));
  const float tx = static_cast<float>(fx - x0);
  const float ty = static_cast<float>(fy - y0);
  const int xa = std::clamp(x0, 0, image.width - 1);
  const int xb = std::clamp(x0 + 1, 0, image.width - 1);
  const int ya = std::clamp(y0, 0, image.height - 1);
  const int yb = std::clamp(y0 + 1, 0, image.height - 1);
  for (int c = 0; c < image.channels; ++c) {
    const float top = (1.0f - tx) * image.at(xa, ya, c) + tx * image.at(xb, ya, c);
    const float bottom = (1.0f - tx) * image.at(xa, yb, c) + tx * image.at(xb, yb, c);
    out[c] = (1.0f - ty) * top + ty * bottom;
  }
  return true;
}

double VignetteFactor(double vignetting, int width, int height, double x, double y) {
  const double dx = x - width / 2.0, dy = y - height / 2.0;
  const double corner2 =
      0.25 * (static_cast<double>(width) * width + static_cast<double>(height) * height);
  return 1 - vignetting * (dx * dx + dy * dy) / corner2;
}

void RemoveVignetting(double vignetting, FloatImage* image) {
  if (vignetting == 0) return;
  for (int y = 0; y < image->height; ++y) {
    for (int x = 0; x < image->width; ++x) {
      const double f = VignetteFactor(vignetting, image->width, image->height, x + 0.5, y + 0.5);
      for (int c = 0; c < image->channels; ++c) {
        image->at(x, y, c) = static_cast<float>(image->at(x, y, c) / f);
      }
    }
  }
}

absl::StatusOr<FloatImage> ApplyOrientation(const FloatImage& image, int exif_orientation) {
  if (exif_orientation < 1 || exif_orientation > 8) {
    return absl::InvalidArgumentError(
        absl::StrCat("EXIF orientation must be 1-8, got ", exif_orientation,
                     "; treat a missing or 0 tag as 1 (pixels already upright)"));
  }
  if (exif_orientation == 1) return image;
  const int w = image.width;
  const int h = image.height;
  const bool swap = exif_orientation >= 5;
  FloatImage out = FloatImage::Filled(swap ? h : w, swap ? w : h, image.channels);
  // For each output (upright) pixel, the stored pixel it shows.
  for (int oy = 0; oy < out.height; ++oy) {
    for (int ox = 0; ox < out.width; ++ox) {
      int sx = ox;
      int sy = oy;
      switch (exif_orientation) {
        case 2:
          sx = w - 1 - ox;
          sy = oy;
          break;
        case 3:
          sx = w - 1 - ox;
          sy = h - 1 - oy;
          break;
        case 4:
          sx = ox;
          sy = h - 1 - oy;
          break;
        case 5:
          sx = oy;
          sy = ox;
          break;
        case 6:
          sx = oy;
          sy = h - 1 - ox;
          break;
        case 7:
          sx = w - 1 - oy;
          sy = h - 1 - ox;
          break;
        case 8:
          sx = w - 1 - oy;
          sy = ox;
          break;
      }
      for (int c = 0; c < image.channels; ++c) out.at(ox, oy, c) = image.at(sx, sy, c);
    }
  }
  return out;
}

}  // namespace svbrdf::common
