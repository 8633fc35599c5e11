#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <type_traits>
#include <utility>

#include "common/image/float_image.h"
#include "common/image/image_io.h"

namespace svbrdf::common {
namespace {

namespace fs = std::filesystem;

class ImageIoTest : public testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(testing::TempDir()) /
           ("image_test_" + std::to_string(::getpid()) + "_" +
            testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  fs::path dir_;
};

// A smooth linear-radiance test pattern (gradients survive JPEG well).
FloatImage Gradient(int width, int height) {
  FloatImage image = FloatImage::Filled(width, height, 3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      image.at(x, y, 0) = SrgbToLinear((x + 0.5f) / width);
      image.at(x, y, 1) = SrgbToLinear((y + 0.5f) / height);
      image.at(x, y, 2) = 0.18f;
    }
  }
  return image;
}

FloatImage Random(int width, int height, int channels, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  FloatImage image = FloatImage::Filled(width, height, channels);
  for (float& v : image.pixels) v = uniform(rng);
  return image;
}

WriteOptions WithExif(const ExifData& exif) {
  WriteOptions options;
  options.exif = exif;
  return options;
}

ExifData PhoneExif() {
  ExifData exif;
  exif.exposure_time_s = 1.0 / 60.0;
  exif.f_number = 1.8;
  exif.iso = 400;
  exif.focal_length_mm = 4.25;
  exif.focal_length_35mm = 26;
  exif.make = "Apple";
  exif.model = "iPhone 12 Pro";
  exif.orientation = 6;
  return exif;
}

TEST(SrgbTest, KnownValues) {
  // IEC 61966-2-1: 0.5 linear encodes to 1.055 * 0.5^(1/2.4) - 0.055 = 0.735357.
  EXPECT_NEAR(LinearToSrgb(0.5f), 0.735357f, 1e-6);
  EXPECT_NEAR(SrgbToLinear(0.735357f), 0.5f, 1e-6);
  EXPECT_NEAR(SrgbToLinear(0.5f), 0.214041f, 1e-6);
  EXPECT_EQ(LinearToSrgb(0.0f), 0.0f);
  EXPECT_NEAR(LinearToSrgb(1.0f), 1.0f, 1e-7);
  EXPECT_NEAR(SrgbToLinear(1.0f), 1.0f, 1e-7);
  // The linear segment and the knee: continuous at 0.0031308 <-> 0.04045.
  EXPECT_FLOAT_EQ(LinearToSrgb(0.001f), 0.01292f);
  EXPECT_FLOAT_EQ(SrgbToLinear(0.02f), 0.02f / 12.92f);
  EXPECT_NEAR(LinearToSrgb(0.0031308f), 0.04045f, 1e-6);
  // Extended range: mirrored below 0, the power law above 1.
  EXPECT_FLOAT_EQ(SrgbToLinear(-0.5f), -SrgbToLinear(0.5f));
  EXPECT_GT(LinearToSrgb(2.0f), 1.0f);
}

TEST(SrgbTest, RoundTrip) {
  for (int i = 0; i <= 1000; ++i) {
    const float linear = i / 1000.0f;
    EXPECT_NEAR(SrgbToLinear(LinearToSrgb(linear)), linear, 2e-7f + 1e-6f * linear);
    const float encoded = i / 1000.0f;
    EXPECT_NEAR(LinearToSrgb(SrgbToLinear(encoded)), encoded, 1e-6f);
  }
}

// Rec. 709 weights, summed in the colour's own precision: float colours exactly as
// 0.2126f r + 0.7152f g + 0.0722f b, double ones (Eigen arrays and expressions alike) as the
// same sum in double.
TEST(LuminanceTest, Rec709WeightsInTheColoursPrecision) {
  static_assert(std::is_same_v<decltype(Luminance(std::declval<const float(&)[3]>())), float>);
  static_assert(std::is_same_v<decltype(Luminance(Eigen::Array3d())), double>);
  EXPECT_NEAR(Luminance(Eigen::Array3d(1, 1, 1)), 1.0, 1e-15);
  EXPECT_EQ(Luminance(Eigen::Array3d(1, 0, 0)), 0.2126);
  EXPECT_EQ(Luminance(Eigen::Array3d(0, 1, 0)), 0.7152);
  EXPECT_EQ(Luminance(Eigen::Array3d(0, 0, 1)), 0.0722);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.5, 4.0);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Array3d a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng));
    EXPECT_EQ(Luminance(a), 0.2126 * a[0] + 0.7152 * a[1] + 0.0722 * a[2]);
    const Eigen::Array3d mean = 0.5 * (a + b);
    EXPECT_EQ(Luminance(0.5 * (a + b)), Luminance(mean));
    const float f[3] = {static_cast<float>(a[0]), static_cast<float>(a[1]),
                        static_cast<float>(a[2])};
    EXPECT_EQ(Luminance(f), 0.2126f * f[0] + 0.7152f * f[1] + 0.0722f * f[2]);
  }
}

TEST_F(ImageIoTest, JpegWithExifRoundTrips) {
  const std::string path = Path("IMG_0001.jpg");
  const FloatImage original = Gradient(96, 64);
  WriteOptions options;
  options.jpeg_quality = 95;
  options.exif = PhoneExif();
  ASSERT_TRUE(WriteImage(path, original, options).ok());

  absl::StatusOr<ExifData> exif = ReadExif(path);
  ASSERT_TRUE(exif.ok()) << exif.status();
  // Exact: the EXIF block stores 1/60, 9/5 and 17/4 as rationals.
  EXPECT_EQ(exif->exposure_time_s, 1.0 / 60.0);
  EXPECT_EQ(exif->f_number, 1.8);
  EXPECT_EQ(exif->iso, 400.0);
  EXPECT_EQ(exif->focal_length_mm, 4.25);
  EXPECT_EQ(exif->focal_length_35mm, 26.0);
  EXPECT_EQ(exif->make, "Apple");
  EXPECT_EQ(exif->model, "iPhone 12 Pro");
  EXPECT_EQ(exif->orientation, 6);

  ExifData from_read;
  absl::StatusOr<FloatImage> image = ReadImage(path, &from_read);
  ASSERT_TRUE(image.ok()) << image.status();
  EXPECT_EQ(from_read.exposure_time_s, 1.0 / 60.0);
  EXPECT_EQ(from_read.orientation, 6);
  ASSERT_EQ(image->width, 96);  // stored pixels: orientation not applied by default
  ASSERT_EQ(image->height, 64);
  ASSERT_EQ(image->channels, 3);
  // Quality 95 on a smooth gradient: within 4 code values in the encoded domain (4:2:0 chroma).
  double max_error = 0.0;
  for (size_t i = 0; i < original.pixels.size(); ++i) {
    max_error = std::max<double>(
        max_error, std::abs(LinearToSrgb(image->pixels[i]) - LinearToSrgb(original.pixels[i])));
  }
  EXPECT_LT(max_error, 4.0 / 255.0);
}

TEST_F(ImageIoTest, ExifValuesOfOtherShapesRoundTrip) {
  const std::string path = Path("b.jpeg");
  ExifData written;
  written.exposure_time_s = 1.0 / 8000.0;
  written.f_number = 2.2;
  written.focal_length_mm = 5.1;
  ASSERT_TRUE(WriteImage(path, Gradient(8, 8), WithExif(written)).ok());
  absl::StatusOr<ExifData> exif = ReadExif(path);
  ASSERT_TRUE(exif.ok()) << exif.status();
  EXPECT_EQ(exif->exposure_time_s, 1.0 / 8000.0);
  EXPECT_EQ(exif->f_number, 2.2);
  EXPECT_EQ(exif->focal_length_mm, 5.1);
  EXPECT_FALSE(exif->iso.has_value());
  EXPECT_FALSE(exif->make.has_value());
  EXPECT_EQ(exif->orientation, 1);

  written.exposure_time_s = 2.5;  // long exposure, > 1 s
  ASSERT_TRUE(WriteImage(path, Gradient(8, 8), WithExif(written)).ok());
  EXPECT_EQ(ReadExif(path)->exposure_time_s, 2.5);
}

// A DSLR's focal-plane tags as a Canon EOS 5DS R writes them (8688 px over 36 mm: 2413.33 px per
// cm), for a photo resized afterwards: PixelXDimension still says the recorded size.
TEST_F(ImageIoTest, FocalPlaneTagsRoundTrip) {
  const std::string path = Path("dslr.jpg");
  ExifData written;
  written.focal_length_mm = 24;
  written.focal_plane_x_resolution = 8688.0 / 3.6;
  written.focal_plane_y_resolution = 5792.0 / 2.4;
  written.focal_plane_resolution_unit = 3;
  written.pixel_x_dimension = 8688;
  written.pixel_y_dimension = 5792;
  ASSERT_TRUE(WriteImage(path, Gradient(24, 16), WithExif(written)).ok());
  absl::StatusOr<ExifData> exif = ReadExif(path);
  ASSERT_TRUE(exif.ok()) << exif.status();
  ASSERT_TRUE(exif->focal_plane_x_resolution.has_value());
  EXPECT_NEAR(*exif->focal_plane_x_resolution, 8688.0 / 3.6, 1e-3);
  ASSERT_TRUE(exif->focal_plane_y_resolution.has_value());
  EXPECT_NEAR(*exif->focal_plane_y_resolution, 5792.0 / 2.4, 1e-3);
  EXPECT_EQ(exif->focal_plane_resolution_unit, 3);
  EXPECT_EQ(exif->pixel_x_dimension, 8688);
  EXPECT_EQ(exif->pixel_y_dimension, 5792);

  // Absent tags stay empty.
  ASSERT_TRUE(WriteImage(path, Gradient(8, 8), WithExif(PhoneExif())).ok());
  exif = ReadExif(path);
  ASSERT_TRUE(exif.ok()) << exif.status();
  EXPECT_FALSE(exif->focal_plane_x_resolution.has_value());
  EXPECT_FALSE(exif->focal_plane_resolution_unit.has_value());
  EXPECT_FALSE(exif->pixel_x_dimension.has_value());

  written.focal_plane_resolution_unit = 7;
  const absl::Status status = WriteImage(path, Gradient(8, 8), WithExif(written));
  EXPECT_NE(status.message().find("exif.focal_plane_resolution_unit"), std::string::npos) << status;
}

TEST_F(ImageIoTest, BadExifIsRejected) {
  ExifData exif;
  exif.iso = 100000;  // EXIF SHORT
  absl::Status status = WriteImage(Path("x.jpg"), Gradient(4, 4), WithExif(exif));
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("exif.iso"), std::string::npos) << status;
  exif = {};
  exif.orientation = 9;
  status = WriteImage(Path("x.jpg"), Gradient(4, 4), WithExif(exif));
  EXPECT_NE(status.message().find("exif.orientation"), std::string::npos) << status;
  EXPECT_FALSE(fs::exists(Path("x.jpg")));
}

TEST_F(ImageIoTest, PngRoundTripsWithinQuantisation) {
  const std::string path = Path("random.png");
  const FloatImage original = Random(37, 23, 3, 1);
  ASSERT_TRUE(WriteImage(path, original).ok());
  absl::StatusOr<FloatImage> image = ReadImage(path);
  ASSERT_TRUE(image.ok()) << image.status();
  ASSERT_EQ(image->pixels.size(), original.pixels.size());
  for (size_t i = 0; i < original.pixels.size(); ++i) {
    // Rounding (not dithering): exactly the nearest 8-bit code, decoded.
    const float code = std::round(LinearToSrgb(original.pixels[i]) * 255.0f);
    EXPECT_FLOAT_EQ(image->pixels[i], SrgbToLinear(code / 255.0f));
    EXPECT_LE(std::abs(LinearToSrgb(image->pixels[i]) - LinearToSrgb(original.pixels[i])),
              0.5f / 255.0f + 1e-6f);
  }
}

TEST_F(ImageIoTest, GreyIsExpandedAndAlphaDropped) {
  FloatImage grey = Random(5, 4, 1, 2);
  ASSERT_TRUE(WriteImage(Path("grey.png"), grey).ok());
  absl::StatusOr<FloatImage> image = ReadImage(Path("grey.png"));
  ASSERT_TRUE(image.ok()) << image.status();
  ASSERT_EQ(image->channels, 3);
  EXPECT_EQ(image->at(3, 2, 0), image->at(3, 2, 2));
  EXPECT_NEAR(image->at(3, 2, 1), grey.at(3, 2, 0), 0.01f);

  FloatImage rgba = Random(5, 4, 4, 3);
  ASSERT_TRUE(WriteImage(Path("rgba.png"), rgba).ok());
  absl::StatusOr<ImageHeader> header = ReadImageHeader(Path("rgba.png"));
  ASSERT_TRUE(header.ok());
  EXPECT_EQ(header->channels, 4);
  image = ReadImage(Path("rgba.png"));
  ASSERT_TRUE(image.ok()) << image.status();
  ASSERT_EQ(image->channels, 3);
  EXPECT_NEAR(image->at(1, 1, 2), rgba.at(1, 1, 2), 0.01f);
}

TEST_F(ImageIoTest, ExrFloatRoundTripIsExact) {
  FloatImage original = Random(19, 11, 3, 4);
  original.at(0, 0, 0) = 37.5f;  // HDR values and negatives survive: no clamping, no encoding
  original.at(1, 0, 1) = -0.25f;
  ASSERT_TRUE(WriteImage(Path("a.exr"), original).ok());
  absl::StatusOr<FloatImage> image = ReadImage(Path("a.exr"));
  ASSERT_TRUE(image.ok()) << image.status();
  EXPECT_EQ(image->pixels, original.pixels);
  EXPECT_EQ(ReadImageHeader(Path("a.exr"))->pixel_type, "float");

  WriteOptions half;
  half.exr_half = true;
  ASSERT_TRUE(WriteImage(Path("h.exr"), original, half).ok());
  EXPECT_EQ(ReadImageHeader(Path("h.exr"))->pixel_type, "half");
  image = ReadImage(Path("h.exr"));
  ASSERT_TRUE(image.ok()) << image.status();
  for (size_t i = 0; i < original.pixels.size(); ++i) {
    // Half has an 11-bit significand: relative error <= 2^-11.
    EXPECT_NEAR(image->pixels[i], original.pixels[i], std::abs(original.pixels[i]) / 2048 + 1e-7);
  }
}

TEST_F(ImageIoTest, FloatTiffIsLinearAndExact) {
  const FloatImage original = Random(7, 6, 3, 5);
  ASSERT_TRUE(WriteImage(Path("a.tif"), original).ok());
  absl::StatusOr<FloatImage> image = ReadImage(Path("a.tif"));
  ASSERT_TRUE(image.ok()) << image.status();
  EXPECT_EQ(image->pixels, original.pixels);
}

TEST_F(ImageIoTest, HeaderIsReadWithoutDecodingPixels) {
  const std::string path = Path("big.png");
  ASSERT_TRUE(WriteImage(path, Random(300, 200, 3, 6)).ok());
  // Cut the file to a third: the header is intact, the pixel data is not.
  fs::resize_file(path, fs::file_size(path) / 3);
  absl::StatusOr<ImageHeader> header = ReadImageHeader(path);
  ASSERT_TRUE(header.ok()) << header.status();
  EXPECT_EQ(header->width, 300);
  EXPECT_EQ(header->height, 200);
  EXPECT_EQ(header->channels, 3);
  EXPECT_EQ(header->format, "png");
  EXPECT_EQ(header->pixel_type, "uint8");
  absl::StatusOr<FloatImage> image = ReadImage(path);
  ASSERT_FALSE(image.ok());
  EXPECT_EQ(image.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(image.status().message().find(path), std::string::npos) << image.status();
  EXPECT_NE(image.status().message().find("truncated"), std::string::npos) << image.status();
}

TEST_F(ImageIoTest, TextFileNamedJpgGivesAClearError) {
  const std::string path = Path("IMG_0042.jpg");
  std::ofstream(path) << "this is not a photo\n";
  for (const absl::Status& status :
       {ReadImage(path).status(), ReadExif(path).status(), ReadImageHeader(path).status()}) {
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(status.message().find(path), std::string::npos) << status;
    EXPECT_NE(status.message().find("not a readable image"), std::string::npos) << status;
  }
}

TEST_F(ImageIoTest, EmptyFileGivesAClearError) {
  const std::string path = Path("IMG_0043.jpg");
  std::ofstream(path).close();
  const absl::Status status = ReadImage(path).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find(path), std::string::npos) << status;
  EXPECT_NE(status.message().find("0 bytes"), std::string::npos) << status;
}

TEST_F(ImageIoTest, MissingFileIsNotFound) {
  const absl::Status status = ReadImage(Path("nope.png")).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  EXPECT_NE(status.message().find("nope.png"), std::string::npos) << status;
  EXPECT_EQ(ReadImage(dir_.string()).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(ImageIoTest, WriteErrorsSayWhatToDo) {
  absl::Status status = WriteImage(Path("a.bmp2"), Gradient(4, 4));
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find(".png"), std::string::npos) << status;
  status = WriteImage(Path("no/such/dir/a.png"), Gradient(4, 4));
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  EXPECT_NE(status.message().find("create it"), std::string::npos) << status;
  FloatImage broken = Gradient(4, 4);
  broken.pixels.pop_back();
  status = WriteImage(Path("a.png"), broken);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("a.png"), std::string::npos) << status;
  // Nothing half-written is left behind.
  EXPECT_TRUE(fs::is_empty(dir_));
}

TEST_F(ImageIoTest, ReadCanApplyOrientation) {
  const std::string path = Path("portrait.jpg");
  // Left half dark, right half bright; stored 64 x 32.
  FloatImage stored = FloatImage::Filled(64, 32, 3, 0.05f);
  for (int y = 0; y < 32; ++y) {
    for (int x = 32; x < 64; ++x) {
      for (int c = 0; c < 3; ++c) stored.at(x, y, c) = 0.8f;
    }
  }
  ASSERT_TRUE(WriteImage(path, stored, WithExif(PhoneExif())).ok());  // orientation 6
  ExifData exif;
  absl::StatusOr<FloatImage> upright = ReadImage(path, &exif, {.apply_exif_orientation = true});
  ASSERT_TRUE(upright.ok()) << upright.status();
  EXPECT_EQ(upright->width, 32);
  EXPECT_EQ(upright->height, 64);
  EXPECT_EQ(exif.orientation, 1);
  // Rotated 90 degrees clockwise, the stored right half is now the bottom half.
  EXPECT_GT(upright->at(16, 60, 0), 0.5f);
  EXPECT_LT(upright->at(16, 3, 0), 0.2f);
}

// A 3 x 2 image whose pixel (x, y) holds 10 y + x.
FloatImage Labelled() {
  FloatImage image = FloatImage::Filled(3, 2, 1);
  for (int y = 0; y < 2; ++y) {
    for (int x = 0; x < 3; ++x) image.at(x, y, 0) = 10.0f * y + x;
  }
  return image;
}

TEST(OrientationTest, SixRotatesClockwise) {
  // Stored:   0  1  2      Upright (rotated 90 degrees clockwise):  10  0
  //          10 11 12                                               11  1
  //                                                                 12  2
  absl::StatusOr<FloatImage> upright = ApplyOrientation(Labelled(), 6);
  ASSERT_TRUE(upright.ok());
  ASSERT_EQ(upright->width, 2);
  ASSERT_EQ(upright->height, 3);
  EXPECT_EQ(upright->pixels, (std::vector<float>{10, 0, 11, 1, 12, 2}));
}

TEST(OrientationTest, AllEightMatchTheExifTable) {
  const std::vector<std::vector<float>> expected = {
      {0, 1, 2, 10, 11, 12},   // 1
      {2, 1, 0, 12, 11, 10},   // 2 mirror left-right
      {12, 11, 10, 2, 1, 0},   // 3 rotate 180
      {10, 11, 12, 0, 1, 2},   // 4 mirror top-bottom
      {0, 10, 1, 11, 2, 12},   // 5 transpose
      {10, 0, 11, 1, 12, 2},   // 6 rotate 90 clockwise
      {12, 2, 11, 1, 10, 0},   // 7 transverse
      {2, 12, 1, 11, 0, 10}};  // 8 rotate 90 counter-clockwise
  for (int orientation = 1; orientation <= 8; ++orientation) {
    absl::StatusOr<FloatImage> upright = ApplyOrientation(Labelled(), orientation);
    ASSERT_TRUE(upright.ok());
    EXPECT_EQ(upright->pixels, expected[orientation - 1]) << "orientation " << orientation;
    EXPECT_EQ(upright->width, orientation >= 5 ? 2 : 3);
  }
  EXPECT_EQ(ApplyOrientation(Labelled(), 0).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ApplyOrientation(Labelled(), 9).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(FloatImageTest, CropAndValidate) {
  absl::StatusOr<FloatImage> crop = Crop(Labelled(), 1, 1, 2, 1);
  ASSERT_TRUE(crop.ok());
  EXPECT_EQ(crop->pixels, (std::vector<float>{11, 12}));
  EXPECT_FALSE(Crop(Labelled(), 2, 0, 2, 1).ok());
  EXPECT_FALSE(Crop(Labelled(), 0, 0, 0, 1).ok());
  FloatImage bad = Labelled();
  bad.pixels.push_back(1.0f);
  EXPECT_NE(bad.Validate().message().find("7 values"), std::string::npos);
  EXPECT_TRUE(Labelled().Validate().ok());
}

TEST(FloatImageTest, BoxDownsampleAverages) {
  const FloatImage image = Random(9, 6, 3, 7);
  const FloatImage small = BoxDownsample(image, 3);
  ASSERT_EQ(small.width, 3);
  ASSERT_EQ(small.height, 2);
  double block = 0.0;
  for (int y = 3; y < 6; ++y) {
    for (int x = 3; x < 6; ++x) block += image.at(x, y, 1);
  }
  EXPECT_NEAR(small.at(1, 1, 1), block / 9.0, 1e-6);
  // A cut border block averages what it holds.
  const FloatImage odd = BoxDownsample(Labelled(), 2);
  ASSERT_EQ(odd.width, 2);
  ASSERT_EQ(odd.height, 1);
  EXPECT_FLOAT_EQ(odd.at(0, 0, 0), (0 + 1 + 10 + 11) / 4.0f);
  EXPECT_FLOAT_EQ(odd.at(1, 0, 0), (2 + 12) / 2.0f);
}

TEST(FloatImageTest, ResizeMatchesBoxAndKeepsTheMean) {
  const FloatImage image = Random(16, 12, 3, 8);
  const FloatImage halved = Resize(image, 8, 6);
  const FloatImage boxed = BoxDownsample(image, 2);
  for (size_t i = 0; i < halved.pixels.size(); ++i) {
    EXPECT_NEAR(halved.pixels[i], boxed.pixels[i], 1e-6);
  }
  // Fractional shrinking keeps the image mean (each input pixel's weight sums to the area ratio).
  const FloatImage odd = Resize(image, 5, 7);
  double mean_in = 0.0, mean_out = 0.0;
  for (float v : image.pixels) mean_in += v;
  for (float v : odd.pixels) mean_out += v;
  EXPECT_NEAR(mean_in / image.pixels.size(), mean_out / odd.pixels.size(), 1e-5);
  // Enlarging a constant image keeps it constant.
  const FloatImage big = Resize(FloatImage::Filled(3, 3, 1, 0.25f), 10, 7);
  for (float v : big.pixels) EXPECT_FLOAT_EQ(v, 0.25f);
}

// 1 - v (r / r_corner)^2: 1 at the centre, 1 - v in the corners; RemoveVignetting undoes it.
TEST(FloatImageTest, VignettingIsRadialAndRemovable) {
  EXPECT_DOUBLE_EQ(VignetteFactor(0.2, 40, 30, 20, 15), 1.0);
  EXPECT_DOUBLE_EQ(VignetteFactor(0.2, 40, 30, 0, 0), 0.8);
  EXPECT_DOUBLE_EQ(VignetteFactor(0.2, 40, 30, 40, 30), 0.8);
  EXPECT_DOUBLE_EQ(VignetteFactor(0.2, 30, 40, 15, 0), VignetteFactor(0.2, 40, 30, 0, 15));
  FloatImage image = FloatImage::Filled(40, 30, 3, 0.5f);
  for (int y = 0; y < 30; ++y) {
    for (int x = 0; x < 40; ++x) {
      for (int c = 0; c < 3; ++c)
        image.at(x, y, c) *= VignetteFactor(0.2, 40, 30, x + 0.5, y + 0.5);
    }
  }
  RemoveVignetting(0.2, &image);
  for (float v : image.pixels) EXPECT_NEAR(v, 0.5f, 1e-6f);
}

TEST(FloatImageTest, SampleBilinearUsesPixelCentres) {
  const FloatImage image = Labelled();
  float value = -1.0f;
  ASSERT_TRUE(SampleBilinear(image, 1.5, 0.5, &value));  // centre of pixel (1, 0)
  EXPECT_FLOAT_EQ(value, 1.0f);
  ASSERT_TRUE(SampleBilinear(image, 2.0, 1.0, &value));  // between (1,0), (2,0), (1,1), (2,1)
  EXPECT_FLOAT_EQ(value, (1 + 2 + 11 + 12) / 4.0f);
  ASSERT_TRUE(SampleBilinear(image, 0.1, 0.5, &value));  // left of the first centre: clamped
  EXPECT_FLOAT_EQ(value, 0.0f);
  EXPECT_FALSE(SampleBilinear(image, -0.01, 0.5, &value));
  EXPECT_FALSE(SampleBilinear(image, 1.0, 2.01, &value));
}

}  // namespace
}  // namespace svbrdf::common
