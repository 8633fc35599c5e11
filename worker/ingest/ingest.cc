#include "worker/ingest/ingest.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <system_error>
#include <utility>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/hash/sha256.h"
#include "common/logging/logging.h"
#include "common/stats/stats.h"
#include "common/status/status_macros.h"
#include "worker/ingest/blur.h"

namespace svbrdf::worker {
namespace {

namespace fs = std::filesystem;

// Hex SHA-256 of the file's bytes, read in 1 MiB chunks (the same digest the server's blob store
// uses for photos).
absl::StatusOr<std::string> Sha256File(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot be opened for reading"));
  common::Sha256 hasher;
  std::vector<char> buffer(1 << 20);
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    const std::streamsize got = in.gcount();
    if (got > 0) hasher.Update(buffer.data(), static_cast<size_t>(got));
  }
  return hasher.FinalHex();
}

// Width and height as a PNG's IHDR or a JPEG's SOF marker claims them, read from the first bytes
// without any decoder (a decompression bomb need not be a file a decoder accepts); empty for
// other formats or unparseable files.
std::optional<std::pair<uint32_t, uint32_t>> SniffClaimedSize(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string head(64 * 1024, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<size_t>(in.gcount()));
  auto byte = [&](size_t i) -> uint32_t { return static_cast<unsigned char>(head[i]); };
  auto be16 = [&](size_t i) { return byte(i) << 8 | byte(i + 1); };
  auto be32 = [&](size_t i) { return be16(i) << 16 | be16(i + 2); };
  if (head.size() >= 24 && head.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0 &&
      head.compare(12, 4, "IHDR") == 0) {
    return std::pair{be32(16), be32(20)};
  }
  if (head.size() >= 4 && byte(0) == 0xFF && byte(1) == 0xD8) {
    size_t pos = 2;
    while (pos + 9 < head.size() && byte(pos) == 0xFF) {
      const uint32_t marker = byte(pos + 1);
      const size_t length = be16(pos + 2);
      // SOF0..SOF15 except DHT (C4), JPG (C8) and DAC (CC): height at +5, width at +7.
      if (marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
        return std::pair{be16(pos + 7), be16(pos + 5)};
      }
      if (marker == 0xDA || length < 2) break;  // start of scan: no SOF before it
      pos += 2 + length;
    }
  }
  return std::nullopt;
}

// The status message without a leading "<path>: " (the report names the photo separately).
std::string Reason(const absl::Status& status, const std::string& path) {
  std::string message(status.message());
  const std::string prefix = path + ": ";
  if (absl::StartsWith(message, prefix)) message = message.substr(prefix.size());
  return message;
}

// "a.jpg, b.jpg, c.jpg and 4 more"
std::string NameList(const std::vector<std::string>& names, size_t max_names = 5) {
  if (names.size() <= max_names) return absl::StrJoin(names, ", ");
  std::vector<std::string> head(names.begin(), names.begin() + max_names);
  return absl::StrCat(absl::StrJoin(head, ", "), " and ", names.size() - max_names, " more");
}

// The rejections grouped by identical reason, in the order each reason first occurs; names keep
// their file order within a group.
struct ReasonGroup {
  std::string reason;
  std::vector<std::string> names;
};
std::vector<ReasonGroup> GroupByReason(const std::vector<RejectedPhoto>& rejected) {
  std::vector<ReasonGroup> groups;
  std::map<std::string, size_t> index;
  for (const RejectedPhoto& r : rejected) {
    auto [it, inserted] = index.emplace(r.reason, groups.size());
    if (inserted) groups.push_back({r.reason, {}});
    groups[it->second].names.push_back(r.name);
  }
  return groups;
}

// One line per distinct reason: "IMG_9003.png: rejected: <reason>" for a photo alone, "12 photos
// rejected: <reason> (a.jpg, b.jpg, c.jpg, d.jpg, e.jpg and 7 more)" for several, instead of one
// identical line per photo (report.json's `rejected` still lists every photo).
std::vector<std::string> RejectionLogLines(const std::vector<RejectedPhoto>& rejected) {
  std::vector<std::string> lines;
  for (const ReasonGroup& group : GroupByReason(rejected)) {
    if (group.names.size() == 1) {
      lines.push_back(absl::StrCat(group.names[0], ": rejected: ", group.reason));
    } else {
      lines.push_back(absl::StrCat(group.names.size(), " photos rejected: ", group.reason, " (",
                                   NameList(group.names), ")"));
    }
  }
  return lines;
}

// Millimetres per FocalPlaneResolutionUnit, empty for 1 ("no absolute unit") and unknown codes;
// an absent unit is EXIF's default, inch.
std::optional<double> MillimetresPerUnit(const std::optional<int>& unit) {
  switch (unit.value_or(2)) {
    case 2:
      return 25.4;
    case 3:
      return 10.0;
    case 4:
      return 1.0;
    case 5:
      return 0.001;
    default:
      return std::nullopt;
  }
}

// The focal-plane part of FocalFromExif: the focal length (pixels of the stored image) from
// FocalLength and FocalPlaneXResolution, or why it cannot be had (in `note`).
std::optional<double> FocalFromFocalPlane(const common::ExifData& exif, int stored_width,
                                          int stored_height, FocalEstimate* estimate) {
  if (!exif.focal_length_mm || !(*exif.focal_length_mm > 0)) {
    estimate->note = "EXIF has neither FocalLengthIn35mmFilm nor FocalLength";
    return std::nullopt;
  }
  if (!exif.focal_plane_x_resolution) {
    estimate->note =
        "EXIF has FocalLength but neither FocalLengthIn35mmFilm nor "
        "FocalPlaneXResolution (the sensor size)";
    return std::nullopt;
  }
  const std::optional<double> mm_per_unit = MillimetresPerUnit(exif.focal_plane_resolution_unit);
  if (!mm_per_unit) {
    estimate->note =
        absl::StrCat("FocalPlaneResolutionUnit ", exif.focal_plane_resolution_unit.value_or(0),
                     " is not a length (2 inch, 3 cm, 4 mm, 5 um)");
    return std::nullopt;
  }
  if (!exif.pixel_x_dimension) {
    estimate->note =
        "EXIF has FocalPlaneXResolution but no PixelXDimension, so the width it "
        "refers to is unknown (the photo may have been resized since the camera "
        "wrote it)";
    return std::nullopt;
  }
  const double px_per_mm_x = *exif.focal_plane_x_resolution / *mm_per_unit;
  const double recorded_w = *exif.pixel_x_dimension;
  const double recorded_h = exif.pixel_y_dimension.value_or(0);
  // The stored photo is the recorded image resized (same aspect) or, rarely, with its pixels
  // turned by 90 degrees and the tag dropped; a different aspect means a crop, which keeps the
  // focal length in pixels but breaks the width ratio.
  double scale = stored_width / recorded_w;
  if (recorded_h > 0) {
    auto same = [](double a, double b) { return std::abs(a - b) <= 0.02 * std::max(a, b); };
    if (same(scale, stored_height / recorded_h)) {
      // resized (or not at all)
    } else if (same(stored_height / recorded_w, stored_width / recorded_h)) {
      scale = stored_height / recorded_w;
    } else {
      estimate->note = absl::StrFormat(
          "the photo's %d x %d pixels do not have the aspect of EXIF's PixelX/YDimension %.0f x "
          "%.0f (cropped?), so the focal-plane resolution does not give the focal length",
          stored_width, stored_height, recorded_w, recorded_h);
      return std::nullopt;
    }
  }
  const double px_per_mm_y =
      exif.focal_plane_y_resolution.value_or(*exif.focal_plane_x_resolution) / *mm_per_unit;
  const double sensor_mm =
      std::max(recorded_w / px_per_mm_x, recorded_h > 0 ? recorded_h / px_per_mm_y : 0.0);
  // Image sensors of cameras and phones are 2-60 mm wide; outside that the tags are wrong.
  if (!(sensor_mm >= 2.0 && sensor_mm <= 100.0)) {
    estimate->note = absl::StrFormat(
        "FocalPlaneXResolution %.4g per unit %d and PixelXDimension %.0f give a %.3g mm sensor, "
        "which no camera has",
        *exif.focal_plane_x_resolution, exif.focal_plane_resolution_unit.value_or(2), recorded_w,
        sensor_mm);
    return std::nullopt;
  }
  estimate->sensor_width_mm = sensor_mm;
  return *exif.focal_length_mm * px_per_mm_x * scale;
}

bool SameFocal(const std::optional<double>& a, const std::optional<double>& b, double tolerance) {
  if (!a || !b) return !a && !b;
  return std::abs(*a - *b) <= tolerance * std::max(*a, *b);
}

// Writes `image` encoded as `extension` ("jpg" or "png") to `target` atomically, whatever the
// target's own extension is.
absl::Status WriteCopy(const common::FloatImage& image, const std::string& extension,
                       const common::WriteOptions& write_options, const fs::path& target) {
  const fs::path temp =
      target.parent_path() / absl::StrCat(".ingest_", target.filename().string(), ".", extension);
  SVBRDF_RETURN_IF_ERROR(common::WriteImage(temp.string(), image, write_options));
  std::error_code error;
  fs::rename(temp, target, error);
  if (error) {
    fs::remove(temp, error);
    return absl::PermissionDeniedError(absl::StrCat(target.string(), ": cannot be written (",
                                                    error.message(),
                                                    "); check that the output folder is writable"));
  }
  return absl::OkStatus();
}

// A photo that passed every check, decoded upright.
struct DecodedPhoto {
  common::ImageHeader header;
  std::string sha256;
  common::ExifData exif;
  common::FloatImage image;
  double blur = 0;  // BlurScore
};

// Names of the accepted photos that the warnings after the loop are about.
struct PhotoNotes {
  std::vector<std::string> missing_time, missing_fnumber, missing_iso, saturated, soft;
  std::vector<std::string> weak_focal;  // no focal length from EXIF
};

// The regular, non-hidden files of photos_dir, sorted; creates images_dir.
absl::StatusOr<std::vector<fs::path>> ListPhotoFiles(const std::string& photos_dir,
                                                     const std::string& images_dir) {
  std::error_code error;
  if (!fs::is_directory(photos_dir, error)) {
    return absl::NotFoundError(absl::StrCat("photo folder ", photos_dir,
                                            " does not exist or is not a folder; pass the folder "
                                            "that holds the photos"));
  }
  fs::create_directories(images_dir, error);
  if (error) {
    return absl::PermissionDeniedError(
        absl::StrCat("cannot create ", images_dir, ": ", error.message()));
  }

  std::vector<fs::path> files;
  for (const fs::directory_entry& entry : fs::directory_iterator(photos_dir, error)) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name[0] == '.') continue;
    if (!entry.is_regular_file(error)) continue;
    files.push_back(entry.path());
  }
  if (error) {
    return absl::PermissionDeniedError(
        absl::StrCat("cannot list ", photos_dir, ": ", error.message()));
  }
  std::sort(files.begin(), files.end());
  return files;
}

// The 99th percentile of each pixel's brightest channel (linear), over at most ~100k pixels.
double BrightPercentile(const common::FloatImage& image) {
  const size_t n = image.NumPixels();
  if (n == 0 || image.channels < 1) return 0;
  const size_t stride = std::max<size_t>(1, n / 100000);
  std::vector<double> brightest;
  brightest.reserve(n / stride + 1);
  for (size_t p = 0; p < n; p += stride) {
    const float* px = &image.pixels[p * image.channels];
    float m = px[0];
    for (int c = 1; c < std::min(3, image.channels); ++c) m = std::max(m, px[c]);
    brightest.push_back(m);
  }
  return common::Quantile(&brightest, 0.99);
}

// Checks one photo cheapest test first and decodes it into *decoded. Returns why the photo is
// rejected, or nothing when it is accepted.
std::optional<std::string> CheckAndDecodePhoto(
    const IngestOptions& options, const fs::path& file,
    const std::map<std::string, std::string>& name_by_hash, DecodedPhoto* decoded) {
  const std::string path = file.string();
  const std::string name = file.filename().string();
  std::error_code error;
  if (name.find_first_of(" \t\r\n") != std::string::npos) {
    return "the file name contains whitespace, which COLMAP's model files cannot hold; rename "
           "the photo (e.g. replace spaces by _) and upload it again";
  }
  const uintmax_t bytes = fs::file_size(file, error);
  if (error) return absl::StrCat("cannot be read (", error.message(), "); upload it again");
  if (bytes == 0) {
    return "file is empty (0 bytes): the upload or copy was cut short; upload it again";
  }
  const double max_pixels = options.max_megapixels * 1e6;
  auto bomb = [&](double width, double height) {
    return absl::StrFormat(
        "header claims %.0f x %.0f pixels (%.0f MP), more than the limit of %.0f MP, so it was "
        "not decoded (a decompression bomb or a huge panorama); resize it or raise "
        "ingest.max_megapixels",
        width, height, width * height / 1e6, options.max_megapixels);
  };
  if (auto claimed = SniffClaimedSize(path);
      claimed && static_cast<double>(claimed->first) * claimed->second > max_pixels) {
    return bomb(claimed->first, claimed->second);
  }
  absl::StatusOr<common::ImageHeader> header = common::ReadImageHeader(path);
  if (!header.ok()) return Reason(header.status(), path);
  const double pixels = static_cast<double>(header->width) * header->height;
  if (pixels > max_pixels) return bomb(header->width, header->height);
  if (std::min(header->width, header->height) < options.min_size_px) {
    return absl::StrFormat(
        "only %d x %d pixels; photos need at least %d pixels on the short side to be matched: "
        "upload the full-resolution original",
        header->width, header->height, options.min_size_px);
  }
  absl::StatusOr<std::string> sha = Sha256File(path);
  if (!sha.ok()) return Reason(sha.status(), path);
  if (auto it = name_by_hash.find(*sha); it != name_by_hash.end()) {
    return absl::StrCat("exact duplicate of ", it->second,
                        " (same bytes); only the first copy is used");
  }
  absl::StatusOr<common::ExifData> exif = common::ReadExif(path);
  if (!exif.ok()) return Reason(exif.status(), path);
  common::ReadImageOptions read_options;
  read_options.apply_exif_orientation = true;
  absl::StatusOr<common::FloatImage> image = common::ReadImage(path, nullptr, read_options);
  if (!image.ok()) {
    return absl::StrCat(Reason(image.status(), path),
                        " (the pixels could not be decoded; the file may be truncated: upload "
                        "it again)");
  }
  if (const double bright = BrightPercentile(*image); bright < options.min_brightness) {
    return absl::StrFormat(
        "black: its brightest pixels reach %.2g%% of white (99th percentile; "
        "ingest.min_brightness %g): was the lens covered, or did the flash not fire? Light the "
        "object with the flash so that it is well exposed",
        100 * bright, options.min_brightness);
  }
  const double blur = BlurScore(*image);
  if (blur > options.max_blur) {
    return absl::StrFormat(
        "blurred: blur score %.2f (0 sharp, 1 flat; ingest.max_blur %g): hold the camera still, "
        "let it focus on the object and take the shot again",
        blur, options.max_blur);
  }
  *decoded =
      DecodedPhoto{*std::move(header), *std::move(sha), *std::move(exif), *std::move(image), blur};
  return std::nullopt;
}

// The report entry of an accepted photo: size, saturation, exposure scale and focal length.
// Notes the photo's name where EXIF lacks a field or too many pixels are saturated.
IngestedPhoto DescribePhoto(const IngestOptions& options, const fs::path& file,
                            const std::string& images_dir, const DecodedPhoto& decoded,
                            PhotoNotes* notes) {
  const std::string name = file.filename().string();
  const common::ExifData& exif = decoded.exif;
  const common::FloatImage& image = decoded.image;
  IngestedPhoto photo;
  photo.name = name;
  photo.source_path = file.string();
  photo.sfm_path = (fs::path(images_dir) / name).string();
  photo.format = decoded.header.format;
  photo.width = image.width;
  photo.height = image.height;
  photo.exif = exif;
  photo.sha256 = decoded.sha256;

  // Saturation: the fraction of pixels with any channel at or above the threshold, in encodings
  // that clip.
  photo.clips = common::ClipsAtWhite(decoded.header);
  size_t saturated_pixels = 0;
  const float threshold = photo.clips ? static_cast<float>(options.saturation_threshold)
                                      : std::numeric_limits<float>::infinity();
  for (size_t p = 0; p < image.NumPixels(); ++p) {
    const float* px = &image.pixels[p * image.channels];
    if (px[0] >= threshold || px[1] >= threshold || px[2] >= threshold) ++saturated_pixels;
  }
  photo.saturated_fraction =
      static_cast<double>(saturated_pixels) / std::max<size_t>(1, image.NumPixels());
  if (photo.saturated_fraction > 0.05) notes->saturated.push_back(name);
  photo.blur = decoded.blur;
  if (photo.blur > options.warn_blur) notes->soft.push_back(name);

  // Exposure scale s = t * ISO/100 / N^2 with defaults for missing fields.
  const double t = exif.exposure_time_s.value_or(options.default_exposure_time_s);
  const double f_number = exif.f_number.value_or(options.default_f_number);
  const double iso = exif.iso.value_or(options.default_iso);
  if (!exif.exposure_time_s) notes->missing_time.push_back(name);
  if (!exif.f_number) notes->missing_fnumber.push_back(name);
  if (!exif.iso) notes->missing_iso.push_back(name);
  photo.exposure_from_exif = exif.exposure_time_s && exif.f_number && exif.iso;
  photo.exposure_scale = t * iso / 100.0 / (f_number * f_number);
  photo.focal = FocalFromExif(exif, decoded.header.width, decoded.header.height,
                              options.default_focal_factor);
  photo.focal_px = photo.focal.focal_px;
  if (photo.focal.weak()) notes->weak_focal.push_back(name);
  return photo;
}

// The copy COLMAP reads: verbatim when the stored pixels are already upright 8-bit-ish
// JPEG/PNG, else re-encoded upright.
absl::Status WriteSfmCopy(const IngestOptions& options, const fs::path& file,
                          const DecodedPhoto& decoded, const std::string& sfm_path) {
  const bool is_jpeg = decoded.header.format == "jpeg";
  const bool is_png = decoded.header.format == "png";
  absl::Status copied;
  if ((is_jpeg || is_png) && decoded.exif.orientation == 1) {
    std::error_code error;
    fs::copy_file(file, sfm_path, fs::copy_options::overwrite_existing, error);
    if (error) {
      copied = absl::PermissionDeniedError(
          absl::StrCat(sfm_path, ": cannot be written (", error.message(), ")"));
    }
  } else {
    common::WriteOptions write_options;
    write_options.jpeg_quality = options.jpeg_quality;
    if (is_jpeg) {
      common::ExifData upright = decoded.exif;
      upright.orientation = 1;
      write_options.exif = upright;
    }
    copied = WriteCopy(decoded.image, is_jpeg ? "jpg" : "png", write_options, sfm_path);
  }
  return copied;
}

// Camera groups: (make, model, upright size, focal within tolerance).
void GroupCameras(double focal_group_tolerance, IngestResult* result) {
  for (IngestedPhoto& photo : result->photos) {
    const std::string make = photo.exif.make.value_or("");
    const std::string model = photo.exif.model.value_or("");
    int found = -1;
    for (size_t g = 0; g < result->groups.size(); ++g) {
      const CameraGroup& group = result->groups[g];
      if (group.make == make && group.model == model && group.width == photo.width &&
          group.height == photo.height && group.focal_source == photo.focal.source &&
          SameFocal(group.focal_px, photo.focal_px, focal_group_tolerance) &&
          SameFocal(group.focal_length_mm, photo.exif.focal_length_mm, focal_group_tolerance)) {
        found = static_cast<int>(g);
        break;
      }
    }
    if (found < 0) {
      found = static_cast<int>(result->groups.size());
      CameraGroup group;
      group.make = make;
      group.model = model;
      group.width = photo.width;
      group.height = photo.height;
      group.focal_px = photo.focal_px;
      group.focal_source = photo.focal.source;
      group.focal_weak = photo.focal.weak();
      group.focal_length_mm = photo.exif.focal_length_mm;
      group.sensor_width_mm = photo.focal.sensor_width_mm;
      result->groups.push_back(std::move(group));
    }
    photo.group = found;
    result->groups[found].members.push_back(photo.name);
  }
}

// Warnings about missing EXIF fields, saturated photos and a mix of cameras.
void AddPhotoWarnings(const IngestOptions& options, const PhotoNotes& notes, IngestResult* result) {
  if (!notes.missing_time.empty()) {
    result->warnings.push_back(absl::StrFormat(
        "%d of %d photos have no EXIF ExposureTime (%s): assumed %g s, so their exposure scale "
        "may be wrong",
        notes.missing_time.size(), result->photos.size(), NameList(notes.missing_time),
        options.default_exposure_time_s));
  }
  if (!notes.missing_fnumber.empty()) {
    result->warnings.push_back(absl::StrFormat(
        "%d of %d photos have no EXIF FNumber (%s): assumed f/%g, so their exposure scale may be "
        "wrong",
        notes.missing_fnumber.size(), result->photos.size(), NameList(notes.missing_fnumber),
        options.default_f_number));
  }
  if (!notes.missing_iso.empty()) {
    result->warnings.push_back(absl::StrFormat(
        "%d of %d photos have no EXIF ISO (%s): assumed ISO %g, so their exposure scale may be "
        "wrong",
        notes.missing_iso.size(), result->photos.size(), NameList(notes.missing_iso),
        options.default_iso));
  }
  if (!notes.saturated.empty()) {
    result->warnings.push_back(absl::StrFormat(
        "%d photos have more than 5%% saturated pixels (%s): those pixels are not used for the "
        "material fit; lower the exposure or move back from the object",
        notes.saturated.size(), NameList(notes.saturated)));
  }
  if (!notes.soft.empty()) {
    result->warnings.push_back(absl::StrFormat(
        "%d photos look soft (blur score above ingest.warn_blur %g: %s): they are used, but "
        "their detail may be lost; retake them holding the camera still",
        notes.soft.size(), options.warn_blur, NameList(notes.soft)));
  }
  if (!notes.weak_focal.empty()) {
    const IngestedPhoto* first = result->Find(notes.weak_focal.front());
    result->warnings.push_back(absl::StrFormat(
        "%d of %d photos give no focal length (%s: %s): assumed %g x the longer side (a 45 "
        "degree view for 1.2), which SfM refines; upload the camera's original files",
        notes.weak_focal.size(), result->photos.size(), NameList(notes.weak_focal),
        first ? first->focal.note : "", options.default_focal_factor));
  }
  if (result->groups.size() > 1) {
    std::vector<std::string> described;
    for (const CameraGroup& group : result->groups) {
      described.push_back(absl::StrCat(group.Describe(), ": ", group.members.size(), " photos"));
    }
    result->warnings.push_back(absl::StrCat(
        result->groups.size(),
        " cameras (make, model, focal length, size): ", absl::StrJoin(described, "; ")));
  }
}

// The error when fewer than options.min_photos photos were accepted, with the rejections' reasons.
absl::Status TooFewPhotosError(const IngestOptions& options, const std::string& photos_dir,
                               const IngestResult& result) {
  std::vector<std::string> reasons;  // one per distinct reason, as in the log
  for (const ReasonGroup& group : GroupByReason(result.rejected)) {
    reasons.push_back(group.names.size() == 1
                          ? absl::StrCat(group.names[0], ": ", group.reason)
                          : absl::StrCat(group.names.size(), " photos (", NameList(group.names),
                                         "): ", group.reason));
  }
  return absl::FailedPreconditionError(absl::StrCat(
      "only ", result.photos.size(), " usable photo", result.photos.size() == 1 ? "" : "s", " in ",
      photos_dir, " (", result.files_seen, " files, ", result.rejected.size(),
      " rejected); at least ", options.min_photos,
      " are needed: take more photos all around the object (30 or more, about 70% overlap)",
      reasons.empty() ? "" : absl::StrCat(". Rejected: ", absl::StrJoin(reasons, "; "))));
}

}  // namespace

absl::Status IngestOptions::Check() const {
  auto bad = [](const std::string& field, const std::string& rule, double value) {
    return absl::InvalidArgumentError(
        absl::StrCat("ingest.", field, " must be ", rule, ", got ", value));
  };
  if (min_photos < 1) return bad("min_photos", ">= 1", min_photos);
  if (min_size_px < 1) return bad("min_size_px", ">= 1", min_size_px);
  if (!(max_megapixels > 0) || !std::isfinite(max_megapixels)) {
    return bad("max_megapixels", "> 0", max_megapixels);
  }
  if (!(saturation_threshold > 0 && saturation_threshold <= 1)) {
    return bad("saturation_threshold", "in (0, 1]", saturation_threshold);
  }
  if (!(min_brightness >= 0 && min_brightness < 1)) {
    return bad("min_brightness", "in [0, 1)", min_brightness);
  }
  if (!(max_blur > 0 && max_blur <= 1)) return bad("max_blur", "in (0, 1]", max_blur);
  if (!(warn_blur > 0 && warn_blur <= 1)) return bad("warn_blur", "in (0, 1]", warn_blur);
  if (!(default_exposure_time_s > 0) || !std::isfinite(default_exposure_time_s)) {
    return bad("default_exposure_time_s", "> 0", default_exposure_time_s);
  }
  if (!(default_f_number > 0) || !std::isfinite(default_f_number)) {
    return bad("default_f_number", "> 0", default_f_number);
  }
  if (!(default_iso > 0) || !std::isfinite(default_iso)) {
    return bad("default_iso", "> 0", default_iso);
  }
  if (jpeg_quality < 1 || jpeg_quality > 100) return bad("jpeg_quality", "1-100", jpeg_quality);
  if (!(focal_group_tolerance >= 0 && focal_group_tolerance < 1)) {
    return bad("focal_group_tolerance", "in [0, 1)", focal_group_tolerance);
  }
  if (!(default_focal_factor >= 0.1 && default_focal_factor <= 10)) {
    return bad("default_focal_factor", "in [0.1, 10]", default_focal_factor);
  }
  return absl::OkStatus();
}

std::string CameraGroup::Describe() const {
  std::string name = absl::StrJoin(
      {make.empty() ? "unknown make" : make, model.empty() ? "unknown model" : model}, " ");
  absl::StrAppend(&name, " ", width, "x", height);
  if (focal_px) {
    absl::StrAppend(&name,
                    absl::StrFormat(" f=%.1fpx (%s)", *focal_px, FocalSourceName(focal_source)));
  } else {
    absl::StrAppend(&name, " focal unknown");
  }
  return name;
}

std::string FocalSourceName(FocalSource source) {
  switch (source) {
    case FocalSource::kExif35mm:
      return "exif_35mm";
    case FocalSource::kFocalPlane:
      return "focal_plane";
    case FocalSource::kTypicalFov:
      break;
  }
  return "typical_fov";
}

FocalEstimate FocalFromExif(const common::ExifData& exif, int stored_width, int stored_height,
                            double default_focal_factor) {
  FocalEstimate estimate;
  const double longer = std::max(stored_width, stored_height);
  if (exif.focal_length_35mm && *exif.focal_length_35mm > 0) {
    estimate.source = FocalSource::kExif35mm;
    estimate.focal_px = *exif.focal_length_35mm * longer / 36.0;
    if (exif.focal_length_mm && *exif.focal_length_mm > 0) {
      estimate.sensor_width_mm = 36.0 * *exif.focal_length_mm / *exif.focal_length_35mm;
    }
    return estimate;
  }
  if (std::optional<double> focal =
          FocalFromFocalPlane(exif, stored_width, stored_height, &estimate)) {
    estimate.source = FocalSource::kFocalPlane;
    estimate.focal_px = *focal;
    return estimate;
  }
  estimate.source = FocalSource::kTypicalFov;
  estimate.focal_px = default_focal_factor * longer;
  return estimate;
}

const IngestedPhoto* IngestResult::Find(const std::string& name) const {
  for (const IngestedPhoto& photo : photos) {
    if (photo.name == name) return &photo;
  }
  return nullptr;
}

absl::StatusOr<IngestResult> RunIngest(const IngestOptions& options, const std::string& photos_dir,
                                       const std::string& images_dir,
                                       const common::Progress& progress,
                                       const common::CancelToken& cancel,
                                       IngestResult* partial_result) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  auto log = common::GetLogger("ingest");
  SVBRDF_ASSIGN_OR_RETURN(const std::vector<fs::path> files,
                          ListPhotoFiles(photos_dir, images_dir));

  IngestResult result;
  result.images_dir = images_dir;
  result.files_seen = static_cast<int>(files.size());
  std::map<std::string, std::string> name_by_hash;
  PhotoNotes notes;
  const int n = static_cast<int>(files.size());

  for (int i = 0; i < n; ++i) {
    SVBRDF_RETURN_IF_ERROR(cancel.Check("ingest"));
    const std::string name = files[i].filename().string();
    progress.Report(common::Stage::kIngest, static_cast<double>(i) / std::max(1, n),
                    absl::StrCat("[", i + 1, "/", n, "] ", name));
    DecodedPhoto decoded;
    if (std::optional<std::string> reason =
            CheckAndDecodePhoto(options, files[i], name_by_hash, &decoded)) {
      // Logged at debug here; the warning lines come after the loop, one per distinct reason.
      log->debug("{}: rejected: {}", name, *reason);
      result.rejected.push_back({name, *reason});
      continue;
    }
    IngestedPhoto photo = DescribePhoto(options, files[i], images_dir, decoded, &notes);
    // A copy that cannot be written is the worker's problem (disk, permissions), not the photo's.
    if (absl::Status copied = WriteSfmCopy(options, files[i], decoded, photo.sfm_path);
        !copied.ok()) {
      return copied;
    }
    name_by_hash[decoded.sha256] = name;
    result.photos.push_back(std::move(photo));
  }

  for (const std::string& line : RejectionLogLines(result.rejected)) log->warn("{}", line);
  GroupCameras(options.focal_group_tolerance, &result);
  AddPhotoWarnings(options, notes, &result);
  for (const std::string& warning : result.warnings) log->warn("{}", warning);

  progress.Report(common::ProgressEvent{
      common::Stage::kIngest,
      1.0,
      absl::StrCat(result.photos.size(), " photos accepted, ", result.rejected.size(), " rejected"),
      {{"accepted", static_cast<double>(result.photos.size())},
       {"rejected", static_cast<double>(result.rejected.size())}}});

  if (static_cast<int>(result.photos.size()) < options.min_photos) {
    absl::Status error = TooFewPhotosError(options, photos_dir, result);
    if (partial_result != nullptr) *partial_result = result;
    return error;
  }
  return result;
}

PhotoCheck CheckPhoto(const IngestOptions& options, const std::string& path) {
  PhotoCheck check;
  DecodedPhoto decoded;
  if (std::optional<std::string> reason = CheckAndDecodePhoto(options, path, {}, &decoded)) {
    check.rejected = *reason;
    return check;
  }
  PhotoNotes notes;
  const IngestedPhoto photo = DescribePhoto(options, path, "", decoded, &notes);
  check.width = photo.width;
  check.height = photo.height;
  if (!notes.missing_time.empty()) {
    check.warnings.push_back(
        absl::StrFormat("no EXIF ExposureTime: assumed %g s", options.default_exposure_time_s));
  }
  if (!notes.missing_fnumber.empty()) {
    check.warnings.push_back(
        absl::StrFormat("no EXIF FNumber: assumed f/%g", options.default_f_number));
  }
  if (!notes.missing_iso.empty()) {
    check.warnings.push_back(absl::StrFormat("no EXIF ISO: assumed ISO %g", options.default_iso));
  }
  if (!notes.saturated.empty()) {
    check.warnings.push_back(absl::StrFormat(
        "%.0f%% of the pixels are saturated (not used for the material fit): lower the exposure "
        "or move back from the object",
        100 * photo.saturated_fraction));
  }
  if (!notes.soft.empty()) {
    check.warnings.push_back(absl::StrFormat(
        "looks soft (blur score %.2f, 0 sharp, 1 flat): hold the camera still and retake it if "
        "the object's detail matters",
        photo.blur));
  }
  return check;
}

}  // namespace svbrdf::worker
