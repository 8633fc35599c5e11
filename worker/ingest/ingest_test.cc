#include "worker/ingest/ingest.h"

#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <string>

#include "absl/strings/str_format.h"
#include "common/image/image_io.h"
#include "common/logging/logging.h"
#include "worker/ingest/blur.h"

namespace svbrdf::worker {
namespace {

namespace fs = std::filesystem;

uint32_t Crc32(const std::string& bytes) {
  uint32_t crc = 0xFFFFFFFFu;
  for (unsigned char c : bytes) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return crc ^ 0xFFFFFFFFu;
}

std::string Be32(uint32_t v) {
  return {static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8),
          static_cast<char>(v)};
}

// A PNG signature plus an IHDR chunk claiming width x height RGB pixels (valid CRC) and an IEND,
// with no pixel data: what a decompression bomb's header looks like.
void WriteClaimingPng(const std::string& path, uint32_t width, uint32_t height) {
  std::string ihdr = "IHDR" + Be32(width) + Be32(height) + std::string("\x08\x02\x00\x00\x00", 5);
  std::string png("\x89PNG\r\n\x1a\n", 8);
  png += Be32(13) + ihdr + Be32(Crc32(ihdr));
  png += Be32(0) + "IEND" + Be32(Crc32("IEND"));
  std::ofstream(path, std::ios::binary) << png;
}

// Noise texture (so that two photos never share bytes) of the given size.
common::FloatImage Noise(int width, int height, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.05f, 0.9f);
  common::FloatImage image = common::FloatImage::Filled(width, height, 3);
  for (float& v : image.pixels) v = u(rng);
  return image;
}

// `image` blurred by a box of 2 * radius + 1 pixels along x, then along y (border repeated).
common::FloatImage BoxBlur(const common::FloatImage& image, int radius) {
  common::FloatImage out = image;
  for (int pass = 0; pass < 2; ++pass) {
    const common::FloatImage in = out;
    for (int y = 0; y < in.height; ++y) {
      for (int x = 0; x < in.width; ++x) {
        for (int c = 0; c < in.channels; ++c) {
          float sum = 0;
          for (int d = -radius; d <= radius; ++d) {
            sum += pass == 0 ? in.at(std::clamp(x + d, 0, in.width - 1), y, c)
                             : in.at(x, std::clamp(y + d, 0, in.height - 1), c);
          }
          out.at(x, y, c) = sum / (2 * radius + 1);
        }
      }
    }
  }
  return out;
}

// A grey disc of radius r (pixels) on black, with a darker stripe across it: a flash photo's
// object with one feature and no texture. Edges are antialiased (4 x 4 samples per pixel), as a
// lens draws them.
common::FloatImage Disc(int width, int height, double r, float level) {
  common::FloatImage image = common::FloatImage::Filled(width, height, 3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      float sum = 0;
      for (int s = 0; s < 16; ++s) {
        const double dx = x + (s % 4 + 0.5) / 4 - width / 2.0;
        const double dy = y + (s / 4 + 0.5) / 4 - height / 2.0;
        if (dx * dx + dy * dy <= r * r) sum += std::abs(dy) < r / 8 ? level / 4 : level;
      }
      for (int c = 0; c < 3; ++c) image.at(x, y, c) = sum / 16;
    }
  }
  return image;
}

common::ExifData PhoneExif(int orientation = 1) {
  common::ExifData exif;
  exif.exposure_time_s = 1.0 / 60.0;
  exif.f_number = 2.0;
  exif.iso = 200;
  exif.focal_length_mm = 4.3;
  exif.focal_length_35mm = 36;
  exif.make = "SynthCam";
  exif.model = "Flash One";
  exif.orientation = orientation;
  return exif;
}

class IngestTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("ingest_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
             "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_ / "photos");
  }
  void TearDown() override { fs::remove_all(root_); }

  std::string Photo(const std::string& name) const { return (root_ / "photos" / name).string(); }
  std::string Images() const { return (root_ / "images").string(); }
  // `gain` scales the (linear) noise: 0.005 makes a black photo.
  void WriteJpeg(const std::string& name, int w, int h, unsigned seed, int orientation = 1,
                 float gain = 1) {
    common::WriteOptions options;
    options.exif = PhoneExif(orientation);
    common::FloatImage image = Noise(w, h, seed);
    for (float& v : image.pixels) v *= gain;
    ASSERT_TRUE(common::WriteImage(Photo(name), image, options).ok());
  }

  fs::path root_;
};

TEST_F(IngestTest, RejectsBadFilesWithReasonsAndKeepsGoodOnes) {
  for (int i = 0; i < 8; ++i) WriteJpeg("good_" + std::to_string(i) + ".jpg", 320, 240, i);
  std::ofstream(Photo("empty.jpg")).close();
  std::ofstream(Photo("notes.jpg")) << "this is not an image, just text named .jpg\n";
  WriteClaimingPng(Photo("bomb.png"), 100000, 100000);
  WriteJpeg("tiny.jpg", 150, 150, 100);
  fs::copy_file(Photo("good_3.jpg"), Photo("good_3_copy.jpg"));
  std::ofstream(Photo(".hidden.jpg")) << "ignored";
  WriteJpeg("with space.jpg", 320, 240, 200);
  WriteJpeg("black.jpg", 320, 240, 300, 1, 0.005f);  // the lens covered

  IngestOptions options;
  absl::StatusOr<IngestResult> result =
      RunIngest(options, (root_ / "photos").string(), Images(), {}, {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->photos.size(), 8u);
  EXPECT_EQ(result->files_seen, 15);
  std::map<std::string, std::string> reasons;
  for (const RejectedPhoto& r : result->rejected) reasons[r.name] = r.reason;
  ASSERT_EQ(reasons.size(), 7u);
  EXPECT_NE(reasons["black.jpg"].find("black"), std::string::npos) << reasons["black.jpg"];
  EXPECT_NE(reasons["black.jpg"].find("flash"), std::string::npos);
  EXPECT_NE(reasons["with space.jpg"].find("whitespace"), std::string::npos);
  EXPECT_NE(reasons["empty.jpg"].find("0 bytes"), std::string::npos) << reasons["empty.jpg"];
  EXPECT_NE(reasons["notes.jpg"].find("not a readable image"), std::string::npos)
      << reasons["notes.jpg"];
  EXPECT_NE(reasons["bomb.png"].find("100000 x 100000"), std::string::npos) << reasons["bomb.png"];
  EXPECT_NE(reasons["bomb.png"].find("not decoded"), std::string::npos);
  EXPECT_NE(reasons["tiny.jpg"].find("150 x 150"), std::string::npos) << reasons["tiny.jpg"];
  EXPECT_NE(reasons["good_3_copy.jpg"].find("duplicate of good_3.jpg"), std::string::npos)
      << reasons["good_3_copy.jpg"];

  // The COLMAP copies: same names, byte-identical for upright JPEGs.
  for (const IngestedPhoto& photo : result->photos) {
    EXPECT_EQ(photo.sfm_path, (fs::path(Images()) / photo.name).string());
    ASSERT_TRUE(fs::exists(photo.sfm_path));
    EXPECT_EQ(fs::file_size(photo.sfm_path), fs::file_size(photo.source_path));
    // s = t * ISO/100 / N^2 = 1/60 * 2 / 4.
    EXPECT_NEAR(photo.exposure_scale, 1.0 / 120.0, 1e-12);
    EXPECT_TRUE(photo.exposure_from_exif);
    ASSERT_TRUE(photo.focal_px.has_value());
    EXPECT_NEAR(*photo.focal_px, 320.0, 1e-9);  // 36 mm equivalent on a 320 px wide image
  }
  EXPECT_FALSE(fs::exists(fs::path(Images()) / "empty.jpg"));
  ASSERT_EQ(result->groups.size(), 1u);
  EXPECT_EQ(result->groups[0].members.size(), 8u);
  EXPECT_TRUE(result->warnings.empty());
}

TEST_F(IngestTest, CheckPhotoGivesOnePhotosVerdictAsIngestWould) {
  const IngestOptions options;
  WriteJpeg("good.jpg", 320, 240, 1, 6);  // stored sideways: the verdict's size is upright
  const PhotoCheck good = CheckPhoto(options, Photo("good.jpg"));
  EXPECT_FALSE(good.rejected.has_value()) << *good.rejected;
  EXPECT_EQ(good.width, 240);
  EXPECT_EQ(good.height, 320);
  EXPECT_TRUE(good.warnings.empty());
  WriteJpeg("black.jpg", 320, 240, 2, 1, 0.005f);
  const PhotoCheck black = CheckPhoto(options, Photo("black.jpg"));
  ASSERT_TRUE(black.rejected.has_value());
  EXPECT_NE(black.rejected->find("black"), std::string::npos);
  std::ofstream(Photo("text.jpg")) << "not a photo";
  const PhotoCheck text = CheckPhoto(options, Photo("text.jpg"));
  ASSERT_TRUE(text.rejected.has_value());
  EXPECT_NE(text.rejected->find("not a readable image"), std::string::npos) << *text.rejected;
  // Accepted with a remark: no exposure fields in EXIF.
  common::WriteOptions bare;
  ASSERT_TRUE(common::WriteImage(Photo("bare.png"), Noise(320, 240, 3), bare).ok());
  const PhotoCheck no_exif = CheckPhoto(options, Photo("bare.png"));
  EXPECT_FALSE(no_exif.rejected.has_value());
  ASSERT_EQ(no_exif.warnings.size(), 3u);
  EXPECT_NE(no_exif.warnings[0].find("ExposureTime"), std::string::npos);
}

TEST(BlurScoreTest, SharpEdgesScoreLowBlurredHighFlatOne) {
  const common::FloatImage disc = Disc(400, 300, 100, 0.5f);
  const double sharp = BlurScore(disc);
  EXPECT_LT(sharp, 0.3);
  const double soft = BlurScore(BoxBlur(disc, 1));
  const double blurred = BlurScore(BoxBlur(disc, 3));
  EXPECT_GT(soft, sharp + 0.1);
  EXPECT_GT(blurred, 0.65);
  EXPECT_GT(blurred, soft);
  EXPECT_EQ(BlurScore(common::FloatImage::Filled(64, 64, 3, 0.3f)), 1.0);
  EXPECT_EQ(BlurScore(common::FloatImage{}), 1.0);
  // A ratio: a dim copy (8x less light) scores within 0.05 of the bright one.
  EXPECT_NEAR(BlurScore(Disc(400, 300, 100, 0.5f / 8)), sharp, 0.05);
}

TEST(BlurScoreTest, MeasuredAtTheSameScaleWhateverTheResolution) {
  // The same scene at 4x the pixels (a 4 MP and a 1 MP shot of it): shrunk to the measure's
  // scale, both score alike; a 2x2 box shrink blurs a little, hence the tolerance.
  const common::FloatImage small = Disc(1000, 750, 250, 0.5f);
  const common::FloatImage large = Disc(2000, 1500, 500, 0.5f);
  EXPECT_NEAR(BlurScore(large), BlurScore(small), 0.1);
}

TEST_F(IngestTest, BlurredPhotosAreRejectedAndSoftOnesRemarked) {
  IngestOptions options;
  common::WriteOptions write;
  write.exif = PhoneExif();
  const common::FloatImage disc = Disc(320, 240, 90, 0.5f);
  ASSERT_TRUE(common::WriteImage(Photo("sharp.jpg"), disc, write).ok());
  ASSERT_TRUE(common::WriteImage(Photo("shaken.jpg"), BoxBlur(disc, 4), write).ok());
  const PhotoCheck sharp = CheckPhoto(options, Photo("sharp.jpg"));
  EXPECT_FALSE(sharp.rejected.has_value()) << *sharp.rejected;
  EXPECT_TRUE(sharp.warnings.empty());
  const PhotoCheck shaken = CheckPhoto(options, Photo("shaken.jpg"));
  ASSERT_TRUE(shaken.rejected.has_value());
  EXPECT_NE(shaken.rejected->find("blurred"), std::string::npos) << *shaken.rejected;
  EXPECT_NE(shaken.rejected->find("hold the camera still"), std::string::npos);
  // Lowering the bar to remark instead: accepted with a warning naming the score.
  options.max_blur = 1;
  options.warn_blur = 0.4;
  const PhotoCheck remarked = CheckPhoto(options, Photo("shaken.jpg"));
  EXPECT_FALSE(remarked.rejected.has_value());
  ASSERT_EQ(remarked.warnings.size(), 1u);
  EXPECT_NE(remarked.warnings[0].find("soft"), std::string::npos) << remarked.warnings[0];
  options.max_blur = 0;
  EXPECT_FALSE(options.Check().ok());
}

TEST_F(IngestTest, TooFewPhotosFailWithTheRejections) {
  for (int i = 0; i < 3; ++i) WriteJpeg("good_" + std::to_string(i) + ".jpg", 320, 240, i);
  std::ofstream(Photo("empty.jpg")).close();
  IngestResult partial;
  absl::StatusOr<IngestResult> result =
      RunIngest(IngestOptions{}, (root_ / "photos").string(), Images(), {}, {}, &partial);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(result.status().message().find("only 3 usable photos"), std::string::npos)
      << result.status();
  EXPECT_NE(result.status().message().find("at least 8"), std::string::npos);
  EXPECT_NE(result.status().message().find("empty.jpg"), std::string::npos);
  EXPECT_EQ(partial.rejected.size(), 1u);
  EXPECT_EQ(partial.photos.size(), 3u);
}

// Counts the non-overlapping occurrences of `needle` in `text`.
int Count(const std::string& text, const std::string& needle) {
  int count = 0;
  for (size_t at = text.find(needle); at != std::string::npos; at = text.find(needle, at + 1)) {
    ++count;
  }
  return count;
}

// The ingest logger's warnings while it lives (spdlog sinks are per logger).
class IngestLogCapture {
 public:
  IngestLogCapture()
      : logger_(common::GetLogger("ingest")),
        sink_(std::make_shared<spdlog::sinks::ostream_sink_mt>(stream_)) {
    sink_->set_level(spdlog::level::warn);
    logger_->sinks().push_back(sink_);
  }
  ~IngestLogCapture() {
    auto& sinks = logger_->sinks();
    sinks.erase(std::remove(sinks.begin(), sinks.end(), sink_), sinks.end());
  }
  std::string Text() const { return stream_.str(); }

 private:
  std::ostringstream stream_;
  std::shared_ptr<spdlog::logger> logger_;
  std::shared_ptr<spdlog::sinks::ostream_sink_mt> sink_;
};

// 12 photos too small for the same reason: report.json's list keeps all 12, the log says it once
// with the count and the first names, and a lone rejection keeps its own line.
TEST_F(IngestTest, RepeatedRejectionReasonsAreLoggedOnce) {
  for (int i = 0; i < 8; ++i) WriteJpeg("good_" + std::to_string(i) + ".jpg", 320, 240, i);
  for (int i = 0; i < 12; ++i) {
    WriteJpeg(absl::StrFormat("tiny_%02d.jpg", i), 160, 120, 100 + i);
  }
  std::ofstream(Photo("empty.jpg")).close();
  IngestOptions options;
  options.min_size_px = 200;
  IngestLogCapture log;
  absl::StatusOr<IngestResult> result =
      RunIngest(options, (root_ / "photos").string(), Images(), {}, {});
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_EQ(result->rejected.size(), 13u);
  for (const RejectedPhoto& r : result->rejected) {
    if (r.name == "empty.jpg") continue;
    EXPECT_NE(r.reason.find("only 160 x 120 pixels"), std::string::npos) << r.name;
  }
  const std::string text = log.Text();
  EXPECT_EQ(Count(text, "only 160 x 120 pixels"), 1) << text;
  EXPECT_EQ(Count(text, "\n"), 2) << text;  // the tiny photos' line and empty.jpg's
  EXPECT_NE(text.find("12 photos rejected: only 160 x 120 pixels; photos need at least 200 "
                      "pixels on the short side"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("(tiny_00.jpg, tiny_01.jpg, tiny_02.jpg, tiny_03.jpg, tiny_04.jpg and 7 "
                      "more)"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("empty.jpg: rejected: file is empty (0 bytes)"), std::string::npos) << text;
  EXPECT_EQ(text.find("tiny_05.jpg"), std::string::npos) << text;
}

// The failure message groups its rejections the same way.
TEST_F(IngestTest, TooFewPhotosMessageGroupsRepeatedReasons) {
  for (int i = 0; i < 3; ++i) WriteJpeg("good_" + std::to_string(i) + ".jpg", 320, 240, i);
  for (int i = 0; i < 7; ++i) {
    WriteJpeg(absl::StrFormat("tiny_%02d.jpg", i), 160, 120, 100 + i);
  }
  IngestOptions options;
  options.min_size_px = 200;
  IngestResult partial;
  absl::StatusOr<IngestResult> result =
      RunIngest(options, (root_ / "photos").string(), Images(), {}, {}, &partial);
  ASSERT_EQ(result.status().code(), absl::StatusCode::kFailedPrecondition) << result.status();
  const std::string message(result.status().message());
  EXPECT_EQ(Count(message, "only 160 x 120 pixels"), 1) << message;
  EXPECT_NE(message.find("Rejected: 7 photos (tiny_00.jpg, tiny_01.jpg, tiny_02.jpg, tiny_03.jpg, "
                         "tiny_04.jpg and 2 more): only 160 x 120 pixels"),
            std::string::npos)
      << message;
  EXPECT_EQ(partial.rejected.size(), 7u);
}

TEST_F(IngestTest, OrientsGroupsAndWarnsAboutMissingExif) {
  // 4 landscape JPEGs, 3 rotated by EXIF (orientation 6: 90 degrees clockwise), 2 PNGs without
  // exposure EXIF.
  for (int i = 0; i < 4; ++i) WriteJpeg("a_" + std::to_string(i) + ".jpg", 320, 240, i);
  for (int i = 0; i < 3; ++i) WriteJpeg("b_" + std::to_string(i) + ".jpg", 320, 240, 10 + i, 6);
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(
        common::WriteImage(Photo("c_" + std::to_string(i) + ".png"), Noise(300, 300, 20 + i)).ok());
  }
  IngestOptions options;
  options.min_photos = 9;
  absl::StatusOr<IngestResult> result =
      RunIngest(options, (root_ / "photos").string(), Images(), {}, {});
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_EQ(result->photos.size(), 9u);
  const IngestedPhoto* rotated = result->Find("b_0.jpg");
  ASSERT_NE(rotated, nullptr);
  EXPECT_EQ(rotated->width, 240);
  EXPECT_EQ(rotated->height, 320);
  absl::StatusOr<common::ImageHeader> copy = common::ReadImageHeader(rotated->sfm_path);
  ASSERT_TRUE(copy.ok()) << copy.status();
  EXPECT_EQ(copy->width, 240);
  EXPECT_EQ(copy->height, 320);
  absl::StatusOr<common::ExifData> copy_exif = common::ReadExif(rotated->sfm_path);
  ASSERT_TRUE(copy_exif.ok());
  EXPECT_EQ(copy_exif->orientation, 1);
  ASSERT_TRUE(rotated->focal_px.has_value());
  EXPECT_NEAR(*rotated->focal_px, 320.0, 1e-9);  // max(w, h) is unchanged by rotation

  ASSERT_EQ(result->groups.size(), 3u);  // landscape, portrait, the PNG camera
  EXPECT_EQ(result->groups[result->Find("a_0.jpg")->group].members.size(), 4u);
  EXPECT_EQ(result->groups[rotated->group].members.size(), 3u);
  // The portrait group is the same lens: the same focal length in pixels.
  EXPECT_NEAR(*result->groups[rotated->group].focal_px,
              *result->groups[result->Find("a_0.jpg")->group].focal_px, 1e-9);
  const IngestedPhoto* png = result->Find("c_1.png");
  ASSERT_NE(png, nullptr);
  EXPECT_FALSE(png->exposure_from_exif);
  EXPECT_EQ(result->groups[png->group].focal_source, FocalSource::kTypicalFov);
  EXPECT_NEAR(png->exposure_scale, 1.0 / 60.0 / 4.0, 1e-12);  // the stated defaults
  bool warned = false;
  for (const std::string& w : result->warnings) {
    if (w.find("no EXIF ExposureTime") != std::string::npos &&
        w.find("c_0.png") != std::string::npos) {
      warned = true;
    }
  }
  EXPECT_TRUE(warned);
}

// EXIF of a full-frame DSLR without a 35 mm-equivalent tag, as rodin-a's Canon EOS 5DS R writes
// it: 24 mm lens, 8688 x 5792 px on 36 x 24 mm (2413.33 px/cm).
common::ExifData DslrExif() {
  common::ExifData exif;
  exif.exposure_time_s = 1.0 / 125.0;
  exif.f_number = 13;
  exif.iso = 200;
  exif.focal_length_mm = 24;
  exif.make = "Canon";
  exif.model = "Canon EOS 5DS R";
  exif.focal_plane_x_resolution = 8688.0 / 3.6;
  exif.focal_plane_y_resolution = 5792.0 / 2.4;
  exif.focal_plane_resolution_unit = 3;
  exif.pixel_x_dimension = 8688;
  exif.pixel_y_dimension = 5792;
  return exif;
}

TEST(FocalFromExifTest, ThirtyFiveMillimetreEquivalentComesFirst) {
  const common::ExifData exif = PhoneExif();  // 36 mm equivalent, 4.3 mm lens
  const FocalEstimate focal = FocalFromExif(exif, 400, 300, 1.2);
  EXPECT_EQ(focal.source, FocalSource::kExif35mm);
  EXPECT_FALSE(focal.weak());
  EXPECT_NEAR(focal.focal_px, 400.0, 1e-9);  // 36 mm on a 36 mm frame: f = the longer side
  ASSERT_TRUE(focal.sensor_width_mm.has_value());
  EXPECT_NEAR(*focal.sensor_width_mm, 4.3, 1e-9);  // crop factor 36 / 4.3
}

// The focal-plane resolution counts pixels of the recorded image: 24 mm * 241.33 px/mm = 5792 px
// at 8688 px wide, 724 px for the same photo resized to 1086 px.
TEST(FocalFromExifTest, FocalPlaneScalesToTheStoredWidth) {
  common::ExifData exif = DslrExif();
  FocalEstimate focal = FocalFromExif(exif, 8688, 5792, 1.2);
  EXPECT_EQ(focal.source, FocalSource::kFocalPlane);
  EXPECT_NEAR(focal.focal_px, 5792.0, 1e-6);
  ASSERT_TRUE(focal.sensor_width_mm.has_value());
  EXPECT_NEAR(*focal.sensor_width_mm, 36.0, 1e-9);
  focal = FocalFromExif(exif, 1086, 724, 1.2);
  EXPECT_EQ(focal.source, FocalSource::kFocalPlane);
  EXPECT_NEAR(focal.focal_px, 724.0, 1e-6);
  // Pixels turned by 90 degrees with the tag dropped: the same focal length.
  focal = FocalFromExif(exif, 724, 1086, 1.2);
  EXPECT_EQ(focal.source, FocalSource::kFocalPlane);
  EXPECT_NEAR(focal.focal_px, 724.0, 1e-6);
  // A crop (other aspect) breaks the width ratio: not used, and the note says why.
  focal = FocalFromExif(exif, 1086, 1086, 1.2);
  EXPECT_EQ(focal.source, FocalSource::kTypicalFov);
  EXPECT_NE(focal.note.find("cropped"), std::string::npos) << focal.note;
}

TEST(FocalFromExifTest, EveryResolutionUnitGivesTheSameFocalLength) {
  common::ExifData exif = DslrExif();
  exif.pixel_y_dimension.reset();
  exif.focal_plane_y_resolution.reset();
  const double px_per_mm = 8688.0 / 36.0;
  for (const auto& [unit, mm] : {std::pair{2, 25.4}, {3, 10.0}, {4, 1.0}, {5, 0.001}}) {
    exif.focal_plane_resolution_unit = unit;
    exif.focal_plane_x_resolution = px_per_mm * mm;
    const FocalEstimate focal = FocalFromExif(exif, 2172, 1448, 1.2);
    EXPECT_EQ(focal.source, FocalSource::kFocalPlane) << "unit " << unit << ": " << focal.note;
    EXPECT_NEAR(focal.focal_px, 24.0 * px_per_mm / 4.0, 1e-6) << "unit " << unit;
  }
  // No unit tag: EXIF's default, inch.
  exif.focal_plane_resolution_unit.reset();
  exif.focal_plane_x_resolution = px_per_mm * 25.4;
  EXPECT_NEAR(FocalFromExif(exif, 8688, 5792, 1.2).focal_px, 5792.0, 1e-6);
  // 1 = "no absolute unit": unusable.
  exif.focal_plane_resolution_unit = 1;
  const FocalEstimate focal = FocalFromExif(exif, 8688, 5792, 1.2);
  EXPECT_EQ(focal.source, FocalSource::kTypicalFov);
  EXPECT_NE(focal.note.find("not a length"), std::string::npos) << focal.note;
}

// rodin-a's case: the photo was resized after the camera wrote EXIF and PixelXDimension is gone,
// so FocalPlaneXResolution (of the 8688 px original) would give 5792 px instead of 724 for a
// 1086 px wide photo: it is not used, and the weak prior is 1.2 * 1086.
TEST(FocalFromExifTest, WithoutPixelDimensionsTheFocalPlaneIsNotTrusted) {
  common::ExifData exif = DslrExif();
  exif.pixel_x_dimension.reset();
  exif.pixel_y_dimension.reset();
  const FocalEstimate focal = FocalFromExif(exif, 1086, 724, 1.2);
  EXPECT_EQ(focal.source, FocalSource::kTypicalFov);
  EXPECT_TRUE(focal.weak());
  EXPECT_NEAR(focal.focal_px, 1.2 * 1086, 1e-9);
  EXPECT_NE(focal.note.find("PixelXDimension"), std::string::npos) << focal.note;
  EXPECT_FALSE(focal.sensor_width_mm.has_value());

  // An implausible sensor (0.9 mm) is refused too.
  exif = DslrExif();
  exif.pixel_x_dimension = 217;
  exif.pixel_y_dimension = 145;
  EXPECT_EQ(FocalFromExif(exif, 217, 145, 1.2).source, FocalSource::kTypicalFov);
  // Nothing at all.
  const FocalEstimate none = FocalFromExif(common::ExifData{}, 640, 480, 0.8);
  EXPECT_EQ(none.source, FocalSource::kTypicalFov);
  EXPECT_NEAR(none.focal_px, 512.0, 1e-9);
  EXPECT_NE(none.note.find("neither FocalLengthIn35mmFilm nor FocalLength"), std::string::npos);
}

// Two lenses on one body, a third set of photos without focal EXIF: one camera per lens, each
// with its focal source, and a warning naming the photos without a focal length.
TEST_F(IngestTest, MixedLensesAndFocalSourcesMakeOneGroupEach) {
  for (int i = 0; i < 3; ++i) {
    common::WriteOptions options;
    options.exif = DslrExif();
    options.exif->pixel_x_dimension = 8688;
    ASSERT_TRUE(
        common::WriteImage(Photo(absl::StrFormat("a_%d.jpg", i)), Noise(543, 362, i), options)
            .ok());
    options.exif->focal_length_mm = 50;
    ASSERT_TRUE(
        common::WriteImage(Photo(absl::StrFormat("b_%d.jpg", i)), Noise(543, 362, 10 + i), options)
            .ok());
    options.exif->pixel_x_dimension.reset();  // resized, origin unknown
    options.exif->pixel_y_dimension.reset();
    ASSERT_TRUE(
        common::WriteImage(Photo(absl::StrFormat("c_%d.jpg", i)), Noise(543, 362, 20 + i), options)
            .ok());
    // The 24 mm lens again, stored sideways (portrait, no Orientation tag): same camera.
    options.exif = DslrExif();
    ASSERT_TRUE(
        common::WriteImage(Photo(absl::StrFormat("d_%d.jpg", i)), Noise(543, 362, 30 + i), options)
            .ok());
  }
  IngestOptions options;
  options.min_photos = 12;
  absl::StatusOr<IngestResult> result =
      RunIngest(options, (root_ / "photos").string(), Images(), {}, {});
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_EQ(result->groups.size(), 3u);
  const CameraGroup& wide = result->groups[result->Find("a_0.jpg")->group];
  const CameraGroup& normal = result->groups[result->Find("b_2.jpg")->group];
  const CameraGroup& unknown = result->groups[result->Find("c_1.jpg")->group];
  EXPECT_EQ(wide.members.size(), 6u);  // a_* and d_*
  EXPECT_EQ(wide.focal_source, FocalSource::kFocalPlane);
  EXPECT_FALSE(wide.focal_weak);
  // Within 1e-4 px: OpenImageIO hands the 2413.33 px/cm rational over as a 32-bit float.
  EXPECT_NEAR(*wide.focal_px, 24.0 * 8688.0 / 36.0 * 543.0 / 8688.0, 1e-4);  // 362 px
  EXPECT_EQ(normal.members.size(), 3u);
  EXPECT_NEAR(*normal.focal_px, 50.0 * 543.0 / 36.0, 1e-4);
  EXPECT_EQ(unknown.members.size(), 3u);
  EXPECT_EQ(unknown.focal_source, FocalSource::kTypicalFov);
  EXPECT_TRUE(unknown.focal_weak);
  ASSERT_TRUE(unknown.focal_length_mm.has_value());
  EXPECT_EQ(*unknown.focal_length_mm, 50.0);
  bool warned = false;
  for (const std::string& w : result->warnings) {
    if (w.find("3 of 12 photos give no focal length") != std::string::npos &&
        w.find("c_0.jpg") != std::string::npos && w.find("PixelXDimension") != std::string::npos) {
      warned = true;
    }
  }
  EXPECT_TRUE(warned);
}

TEST_F(IngestTest, ChecksOptionsAndFolder) {
  IngestOptions options;
  options.min_photos = 0;
  EXPECT_NE(options.Check().message().find("ingest.min_photos"), std::string::npos);
  options = IngestOptions{};
  options.max_megapixels = -1;
  EXPECT_NE(options.Check().message().find("ingest.max_megapixels"), std::string::npos);
  options = IngestOptions{};
  options.default_focal_factor = 0;
  EXPECT_NE(options.Check().message().find("ingest.default_focal_factor"), std::string::npos);
  EXPECT_EQ(
      RunIngest(IngestOptions{}, (root_ / "missing").string(), Images(), {}, {}).status().code(),
      absl::StatusCode::kNotFound);
  common::CancelToken cancel;
  cancel.Cancel();
  WriteJpeg("a.jpg", 320, 240, 1);
  EXPECT_EQ(
      RunIngest(IngestOptions{}, (root_ / "photos").string(), Images(), {}, cancel).status().code(),
      absl::StatusCode::kCancelled);
}

}  // namespace
}  // namespace svbrdf::worker
