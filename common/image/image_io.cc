#include "common/image/image_io.h"

#include <OpenImageIO/imageio.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <system_error>
#include <tuple>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/status/status_macros.h"

namespace svbrdf::common {
namespace {

namespace fs = std::filesystem;

constexpr int64_t kMaxPixels = int64_t{1} << 28;  // 268 Mpx: 3.2 GB as float RGB
constexpr char kSupportedRead[] =
    "JPEG, PNG, TIFF, OpenEXR, HEIF/HEIC, WebP, HDR and camera RAW are supported";

// OpenImageIO reports failures through a per-thread global; this fetches and clears it.
std::string OiioError() {
  std::string message = OIIO::geterror();
  while (!message.empty() && (message.back() == '\n' || message.back() == ' ')) message.pop_back();
  return message.empty() ? "no detail from OpenImageIO" : message;
}

// `status` with its message prefixed by the file it is about.
absl::Status WithPath(const std::string& path, const absl::Status& status) {
  return absl::Status(status.code(), absl::StrCat(path, ": ", status.message()));
}

// NotFound / InvalidArgument for paths that cannot hold an image, before OIIO sees them (OIIO's
// own messages for these cases do not say what is wrong).
absl::Status CheckReadableFile(const std::string& path) {
  std::error_code error;
  const fs::file_status status = fs::status(path, error);
  if (error || !fs::exists(status)) {
    return absl::NotFoundError(
        absl::StrCat(path, ": no such file; check the path (relative paths start at ",
                     fs::current_path(error).string(), ")"));
  }
  if (!fs::is_regular_file(status)) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": not a regular file (a directory?); pass the image file itself"));
  }
  const uintmax_t size = fs::file_size(path, error);
  if (!error && size == 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        path,
        ": file is empty (0 bytes), so it holds no image; the upload or copy was probably "
        "cut short: upload or export it again"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<OIIO::ImageInput>> OpenInput(const std::string& path) {
  if (absl::Status readable = CheckReadableFile(path); !readable.ok()) return readable;
  // Colour as stored: PNG and TIFF keep straight alpha, which OIIO would otherwise premultiply
  // into the colour that ReadImage keeps after dropping alpha.
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);
  std::unique_ptr<OIIO::ImageInput> input = OIIO::ImageInput::open(path, &config);
  if (!input) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": not a readable image (", OiioError(), "). ", kSupportedRead,
                     "; check that the file is complete and that its content matches its "
                     "extension"));
  }
  const OIIO::ImageSpec& spec = input->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": header says ", spec.width, " x ",
                                                   spec.height, " pixels, ", spec.nchannels,
                                                   " channels; the file is corrupt"));
  }
  return input;
}

// A value OIIO decoded from an EXIF RATIONAL into a 32-bit float, back to the number the writer
// most likely meant: 1/N when that rounds to the same float (exposure times), else the shortest
// decimal that does (f-numbers and focal lengths such as 1.8 or 4.25).
double RecoverRational(float value) {
  if (!(value > 0.0f) || !std::isfinite(value)) return value;
  const double n = std::round(1.0 / value);
  if (n >= 2.0 && n < 4294967296.0) {
    const float candidate = static_cast<float>(1.0 / n);
    if (candidate == value || std::nextafter(candidate, 0.0f) == value ||
        std::nextafter(candidate, 1.0f) == value) {
      return 1.0 / n;
    }
  }
  char buffer[32];
  const std::to_chars_result printed = std::to_chars(buffer, buffer + sizeof(buffer), value);
  double shortest = value;
  std::from_chars(buffer, printed.ptr, shortest);
  return shortest;
}

std::optional<double> FindNumber(const OIIO::ImageSpec& spec, const char* name, bool rational) {
  const OIIO::ParamValue* param = spec.find_attribute(name);
  if (!param || param->type().basetype == OIIO::TypeDesc::STRING) return std::nullopt;
  // get_float() gives 0 for some integer types (OpenEXR's unsigned attributes): read them whole.
  const OIIO::TypeDesc type = param->type();
  const bool integer =
      type.basetype >= OIIO::TypeDesc::UINT8 && type.basetype <= OIIO::TypeDesc::INT64;
  const float value = integer ? static_cast<float>(param->get_int()) : param->get_float();
  if (!std::isfinite(value)) return std::nullopt;
  // OIIO stores EXIF RATIONALs as floats; integer tags (SHORT) are exact already.
  if (rational && param->type().is_floating_point()) return RecoverRational(value);
  return static_cast<double>(value);
}

std::optional<std::string> FindString(const OIIO::ImageSpec& spec, const char* name) {
  const OIIO::ParamValue* param = spec.find_attribute(name, OIIO::TypeDesc::STRING);
  if (!param) return std::nullopt;
  std::string value = param->get_string();
  while (!value.empty() && (value.back() == ' ' || value.back() == '\0')) value.pop_back();
  if (value.empty()) return std::nullopt;
  return value;
}

ExifData ExifFromSpec(const OIIO::ImageSpec& spec) {
  ExifData exif;
  exif.exposure_time_s = FindNumber(spec, "ExposureTime", /*rational=*/true);
  exif.f_number = FindNumber(spec, "FNumber", true);
  // OIIO reads tag 0x8827 under its EXIF 2.3 name; older writers' name kept as a fallback.
  exif.iso = FindNumber(spec, "Exif:PhotographicSensitivity", false);
  if (!exif.iso) exif.iso = FindNumber(spec, "Exif:ISOSpeedRatings", false);
  exif.focal_length_mm = FindNumber(spec, "Exif:FocalLength", true);
  exif.focal_length_35mm = FindNumber(spec, "Exif:FocalLengthIn35mmFilm", false);
  if (exif.focal_length_35mm && *exif.focal_length_35mm <= 0.0) exif.focal_length_35mm.reset();
  exif.make = FindString(spec, "Make");
  exif.model = FindString(spec, "Model");
  exif.orientation = spec.get_int_attribute("Orientation", 1);
  exif.focal_plane_x_resolution = FindNumber(spec, "Exif:FocalPlaneXResolution", true);
  exif.focal_plane_y_resolution = FindNumber(spec, "Exif:FocalPlaneYResolution", true);
  for (std::optional<double>* r :
       {&exif.focal_plane_x_resolution, &exif.focal_plane_y_resolution}) {
    if (*r && !(**r > 0.0)) r->reset();
  }
  if (std::optional<double> unit = FindNumber(spec, "Exif:FocalPlaneResolutionUnit", false)) {
    exif.focal_plane_resolution_unit = static_cast<int>(std::lround(*unit));
  }
  // Sizes of 0 (some editors) or beyond int say nothing.
  auto dimension = [&](const char* name) -> std::optional<int> {
    const std::optional<double> value = FindNumber(spec, name, false);
    if (!value || !(*value >= 1.0 && *value < 2147483648.0)) return std::nullopt;
    return static_cast<int>(std::lround(*value));
  };
  exif.pixel_x_dimension = dimension("Exif:PixelXDimension");
  exif.pixel_y_dimension = dimension("Exif:PixelYDimension");
  return exif;
}

bool DeclaresLinear(const OIIO::ImageSpec& spec) {
  const std::string colour_space =
      absl::AsciiStrToLower(std::string(spec.get_string_attribute("oiio:ColorSpace")));
  return absl::StrContains(colour_space, "linear");
}

// SrgbToLinear for every code value of an n-bit integer format.
const std::vector<float>& DecodeTable(int bits) {
  static const std::vector<float>* const tables[2] = {
      [] {
        auto* table = new std::vector<float>(256);
        for (int i = 0; i < 256; ++i) (*table)[i] = SrgbToLinear(i / 255.0f);
        return table;
      }(),
      [] {
        auto* table = new std::vector<float>(65536);
        for (int i = 0; i < 65536; ++i) (*table)[i] = SrgbToLinear(i / 65535.0f);
        return table;
      }(),
  };
  return *tables[bits == 8 ? 0 : 1];
}

// ------------------------------------------------------------------------------------------
// EXIF writing. OpenImageIO 2.4 encodes EXIF rationals from floats with 6 decimals (1/60 s
// becomes 16666/1000000), so JPEG EXIF is built here and spliced into the file OIIO wrote.

// p/q close to `value` > 0 with p, q < 2^32: 1/N exactly when 1/value is an integer, else the
// first continued-fraction convergent within 1e-12 relative.
std::pair<uint32_t, uint32_t> ToRational(double value) {
  constexpr double kMax = 4294967295.0;
  if (!(value > 0.0) || !std::isfinite(value)) return {0, 1};
  if (value >= kMax) return {static_cast<uint32_t>(kMax), 1};
  const double inverse = std::round(1.0 / value);
  if (value < 1.0 && inverse <= kMax && 1.0 / inverse == value) {
    return {1, static_cast<uint32_t>(inverse)};
  }
  // Convergents h/k of the continued fraction of value.
  double h_prev = 1.0, h = std::floor(value);
  double k_prev = 0.0, k = 1.0;
  double remainder = value - std::floor(value);
  while (std::abs(h / k - value) > 1e-12 * value && remainder > 1e-15) {
    const double x = 1.0 / remainder;
    const double a = std::floor(x);
    remainder = x - a;
    const double h_next = a * h + h_prev;
    const double k_next = a * k + k_prev;
    if (h_next > kMax || k_next > kMax) break;
    h_prev = h;
    k_prev = k;
    h = h_next;
    k = k_next;
  }
  if (h == 0.0) return {1, static_cast<uint32_t>(std::min(kMax, std::round(1.0 / value)))};
  return {static_cast<uint32_t>(h), static_cast<uint32_t>(k)};
}

// Little-endian TIFF-structure writer for one IFD.
class IfdBuilder {
 public:
  enum Type : uint16_t { kAscii = 2, kShort = 3, kLong = 4, kRational = 5, kUndefined = 7 };

  void Ascii(uint16_t tag, const std::string& text) {
    std::string bytes = text;
    bytes.push_back('\0');
    Add(tag, kAscii, static_cast<uint32_t>(bytes.size()), bytes);
  }
  void Short(uint16_t tag, uint16_t value) { Add(tag, kShort, 1, Le16(value)); }
  void Long(uint16_t tag, uint32_t value) { Add(tag, kLong, 1, Le32(value)); }
  void Rational(uint16_t tag, double value) {
    const auto [num, den] = ToRational(value);
    Add(tag, kRational, 1, Le32(num) + Le32(den));
  }
  void Undefined(uint16_t tag, const std::string& bytes) {
    Add(tag, kUndefined, static_cast<uint32_t>(bytes.size()), bytes);
  }
  bool empty() const { return entries_.empty(); }

  // Bytes of the IFD (entries, next-IFD offset 0, then out-of-line values) placed at `offset`
  // from the TIFF header.
  size_t Size() const {
    size_t size = 2 + 12 * entries_.size() + 4;
    for (const Entry& e : entries_) {
      if (e.value.size() > 4) size += (e.value.size() + 1) & ~size_t{1};
    }
    return size;
  }
  std::string Serialize(uint32_t offset) const {
    std::vector<Entry> sorted = entries_;
    std::sort(sorted.begin(), sorted.end(),
              [](const Entry& a, const Entry& b) { return a.tag < b.tag; });
    std::string head = Le16(static_cast<uint16_t>(sorted.size()));
    std::string data;
    uint32_t data_offset = offset + static_cast<uint32_t>(2 + 12 * sorted.size() + 4);
    for (const Entry& e : sorted) {
      head += Le16(e.tag) + Le16(e.type) + Le32(e.count);
      if (e.value.size() <= 4) {
        head += e.value + std::string(4 - e.value.size(), '\0');
      } else {
        head += Le32(data_offset + static_cast<uint32_t>(data.size()));
        data += e.value;
        if (data.size() % 2) data.push_back('\0');  // word alignment
      }
    }
    return head + Le32(0) + data;
  }

 private:
  struct Entry {
    uint16_t tag;
    uint16_t type;
    uint32_t count;
    std::string value;
  };
  static std::string Le16(uint16_t v) {
    return {static_cast<char>(v & 0xff), static_cast<char>(v >> 8)};
  }
  static std::string Le32(uint32_t v) {
    return Le16(static_cast<uint16_t>(v & 0xffff)) + Le16(static_cast<uint16_t>(v >> 16));
  }
  void Add(uint16_t tag, uint16_t type, uint32_t count, std::string value) {
    entries_.push_back({tag, type, count, std::move(value)});
  }
  std::vector<Entry> entries_;
};

absl::StatusOr<uint16_t> ToShort(double value, const char* field) {
  if (!(value >= 0.0 && value <= 65535.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("exif.", field, " = ", value, " does not fit EXIF's 16-bit field (0-65535)"));
  }
  return static_cast<uint16_t>(std::lround(value));
}

// The focal-plane resolution and pixel dimensions of `exif` into the Exif IFD.
absl::Status AddFocalPlane(const ExifData& exif, IfdBuilder* exif_ifd) {
  if (exif.focal_plane_x_resolution) exif_ifd->Rational(0xA20E, *exif.focal_plane_x_resolution);
  if (exif.focal_plane_y_resolution) exif_ifd->Rational(0xA20F, *exif.focal_plane_y_resolution);
  if (exif.focal_plane_resolution_unit) {
    const int unit = *exif.focal_plane_resolution_unit;
    if (unit < 1 || unit > 5) {
      return absl::InvalidArgumentError(absl::StrCat(
          "exif.focal_plane_resolution_unit must be 1-5 (2 inch, 3 cm, 4 mm), got ", unit));
    }
    exif_ifd->Short(0xA210, static_cast<uint16_t>(unit));
  }
  for (const auto& [value, tag, field] :
       {std::tuple{exif.pixel_x_dimension, uint16_t{0xA002}, "pixel_x_dimension"},
        std::tuple{exif.pixel_y_dimension, uint16_t{0xA003}, "pixel_y_dimension"}}) {
    if (!value) continue;
    if (*value < 1) {
      return absl::InvalidArgumentError(
          absl::StrCat("exif.", field, " must be >= 1 pixel, got ", *value));
    }
    exif_ifd->Long(tag, static_cast<uint32_t>(*value));
  }
  return absl::OkStatus();
}

// The APP1 payload ("Exif\0\0" + TIFF structure) for `exif`.
absl::StatusOr<std::string> BuildExifPayload(const ExifData& exif) {
  if (exif.orientation < 1 || exif.orientation > 8) {
    return absl::InvalidArgumentError(
        absl::StrCat("exif.orientation must be 1-8, got ", exif.orientation));
  }
  for (const auto& [value, field] :
       {std::pair{exif.exposure_time_s, "exposure_time_s"}, std::pair{exif.f_number, "f_number"},
        std::pair{exif.focal_length_mm, "focal_length_mm"},
        std::pair{exif.focal_plane_x_resolution, "focal_plane_x_resolution"},
        std::pair{exif.focal_plane_y_resolution, "focal_plane_y_resolution"}}) {
    if (value && !(*value > 0.0 && std::isfinite(*value))) {
      return absl::InvalidArgumentError(
          absl::StrCat("exif.", field, " must be positive and finite, got ", *value));
    }
  }
  IfdBuilder exif_ifd;
  if (exif.exposure_time_s) exif_ifd.Rational(0x829A, *exif.exposure_time_s);
  if (exif.f_number) exif_ifd.Rational(0x829D, *exif.f_number);
  if (exif.iso) {
    absl::StatusOr<uint16_t> iso = ToShort(*exif.iso, "iso");
    if (!iso.ok()) return iso.status();
    exif_ifd.Short(0x8827, *iso);
  }
  if (exif.focal_length_mm) exif_ifd.Rational(0x920A, *exif.focal_length_mm);
  if (exif.focal_length_35mm) {
    absl::StatusOr<uint16_t> f35 = ToShort(*exif.focal_length_35mm, "focal_length_35mm");
    if (!f35.ok()) return f35.status();
    exif_ifd.Short(0xA405, *f35);
  }
  SVBRDF_RETURN_IF_ERROR(AddFocalPlane(exif, &exif_ifd));
  if (!exif_ifd.empty()) exif_ifd.Undefined(0x9000, "0230");  // ExifVersion, mandatory
  // IFD0 points to the Exif IFD, which follows it; its size does not depend on that offset.
  auto make_ifd0 = [&](uint32_t exif_ifd_offset) {
    IfdBuilder ifd0;
    if (exif.make) ifd0.Ascii(0x010F, *exif.make);
    if (exif.model) ifd0.Ascii(0x0110, *exif.model);
    ifd0.Short(0x0112, static_cast<uint16_t>(exif.orientation));
    if (!exif_ifd.empty()) ifd0.Long(0x8769, exif_ifd_offset);
    return ifd0;
  };
  constexpr uint32_t kIfd0Offset = 8;  // right after the 8-byte TIFF header
  const uint32_t exif_offset = kIfd0Offset + static_cast<uint32_t>(make_ifd0(0).Size());
  const IfdBuilder ifd0 = make_ifd0(exif_offset);
  std::string payload("Exif\0\0", 6);
  payload += std::string("II*\0\x08\0\0\0", 8);  // little-endian, IFD0 at offset 8
  payload += ifd0.Serialize(kIfd0Offset);
  if (!exif_ifd.empty()) payload += exif_ifd.Serialize(exif_offset);
  if (payload.size() > 65533) {
    return absl::InvalidArgumentError(
        absl::StrCat("EXIF block of ", payload.size(),
                     " bytes exceeds JPEG's 64 KiB segment limit; shorten make/model"));
  }
  return payload;
}

// `jpeg` with its leading Exif APP1 segments replaced by one holding `payload`, placed after a
// leading JFIF APP0 if there is one (as cameras and libjpeg-based tools do).
absl::StatusOr<std::string> SpliceExif(const std::string& jpeg, const std::string& payload) {
  auto byte = [&](size_t i) { return static_cast<unsigned char>(jpeg[i]); };
  if (jpeg.size() < 4 || byte(0) != 0xFF || byte(1) != 0xD8) {
    return absl::InternalError("OpenImageIO wrote a JPEG without a start-of-image marker");
  }
  std::string segment = {static_cast<char>(0xFF), static_cast<char>(0xE1)};
  const size_t length = payload.size() + 2;
  segment += static_cast<char>(length >> 8);
  segment += static_cast<char>(length & 0xff);
  segment += payload;

  std::string out = jpeg.substr(0, 2);
  size_t pos = 2;
  bool inserted = false;
  // Walk the APPn segments that precede the image data.
  while (pos + 4 <= jpeg.size() && byte(pos) == 0xFF && byte(pos + 1) >= 0xE0 &&
         byte(pos + 1) <= 0xEF) {
    const size_t seg_len = (byte(pos + 2) << 8 | byte(pos + 3)) + 2;
    if (pos + seg_len > jpeg.size()) break;
    const bool is_exif = byte(pos + 1) == 0xE1 && jpeg.compare(pos + 4, 6, "Exif\0\0", 6) == 0;
    const bool is_jfif = byte(pos + 1) == 0xE0 && jpeg.compare(pos + 4, 5, "JFIF\0", 5) == 0;
    if (!inserted && !is_jfif) {
      out += segment;
      inserted = true;
    }
    if (!is_exif) out.append(jpeg, pos, seg_len);
    pos += seg_len;
  }
  if (!inserted) out += segment;
  out.append(jpeg, pos, std::string::npos);
  return out;
}

void SetOiioExif(const ExifData& exif, OIIO::ImageSpec* spec) {
  if (exif.exposure_time_s)
    spec->attribute("ExposureTime", static_cast<float>(*exif.exposure_time_s));
  if (exif.f_number) spec->attribute("FNumber", static_cast<float>(*exif.f_number));
  if (exif.iso) spec->attribute("Exif:ISOSpeedRatings", static_cast<int>(std::lround(*exif.iso)));
  if (exif.focal_length_mm) {
    spec->attribute("Exif:FocalLength", static_cast<float>(*exif.focal_length_mm));
  }
  if (exif.focal_length_35mm) {
    spec->attribute("Exif:FocalLengthIn35mmFilm",
                    static_cast<int>(std::lround(*exif.focal_length_35mm)));
  }
  if (exif.make) spec->attribute("Make", *exif.make);
  if (exif.model) spec->attribute("Model", *exif.model);
  spec->attribute("Orientation", exif.orientation);
  if (exif.focal_plane_x_resolution) {
    spec->attribute("Exif:FocalPlaneXResolution",
                    static_cast<float>(*exif.focal_plane_x_resolution));
  }
  if (exif.focal_plane_y_resolution) {
    spec->attribute("Exif:FocalPlaneYResolution",
                    static_cast<float>(*exif.focal_plane_y_resolution));
  }
  if (exif.focal_plane_resolution_unit) {
    spec->attribute("Exif:FocalPlaneResolutionUnit", *exif.focal_plane_resolution_unit);
  }
  if (exif.pixel_x_dimension) spec->attribute("Exif:PixelXDimension", *exif.pixel_x_dimension);
  if (exif.pixel_y_dimension) spec->attribute("Exif:PixelYDimension", *exif.pixel_y_dimension);
}

uint8_t Quantize(float value) {
  if (!(value > 0.0f)) return 0;  // also NaN
  if (value >= 1.0f) return 255;
  return static_cast<uint8_t>(std::lround(value * 255.0f));
}

absl::StatusOr<std::string> ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::InternalError(absl::StrCat(path, ": cannot reopen the file just written"));
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace

bool ClipsAtWhite(const ImageHeader& header) {
  const std::string& type = header.pixel_type;
  return type != "half" && type != "float" && type != "double";
}

absl::StatusOr<ImageHeader> ReadImageHeader(const std::string& path) {
  absl::StatusOr<std::unique_ptr<OIIO::ImageInput>> input_or = OpenInput(path);
  if (!input_or.ok()) return input_or.status();
  OIIO::ImageInput* input = input_or->get();
  const OIIO::ImageSpec& spec = input->spec();
  ImageHeader header;
  header.width = spec.width;
  header.height = spec.height;
  header.channels = spec.nchannels;
  header.format = input->format_name();
  header.pixel_type = spec.format.c_str();
  input->close();
  return header;
}

absl::StatusOr<ExifData> ReadExif(const std::string& path) {
  absl::StatusOr<std::unique_ptr<OIIO::ImageInput>> input = OpenInput(path);
  if (!input.ok()) return input.status();
  ExifData exif = ExifFromSpec((*input)->spec());
  (*input)->close();
  return exif;
}

absl::StatusOr<FloatImage> ReadImage(const std::string& path, ExifData* exif,
                                     const ReadImageOptions& options) {
  absl::StatusOr<std::unique_ptr<OIIO::ImageInput>> input_or = OpenInput(path);
  if (!input_or.ok()) return input_or.status();
  OIIO::ImageInput* input = input_or->get();
  const OIIO::ImageSpec spec = input->spec();
  if (spec.deep) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": deep (multi-sample) images are not supported; flatten it first"));
  }
  const int64_t num_pixels = int64_t{spec.width} * spec.height;
  if (num_pixels > kMaxPixels) {
    return absl::ResourceExhaustedError(absl::StrCat(path, ": ", spec.width, " x ", spec.height,
                                                     " pixels is more than the ", kMaxPixels,
                                                     " this service decodes; downscale the photo"));
  }
  ExifData file_exif = ExifFromSpec(spec);

  // Channels to read: grey (1, or grey + alpha) or the first three.
  const int read_channels = spec.nchannels >= 3 ? 3 : 1;
  const bool floating = spec.format.is_floating_point();
  const bool decode_srgb = !floating && !DeclaresLinear(spec);
  const OIIO::TypeDesc::BASETYPE base = static_cast<OIIO::TypeDesc::BASETYPE>(spec.format.basetype);
  const int table_bits = !decode_srgb                     ? 0
                         : base == OIIO::TypeDesc::UINT8  ? 8
                         : base == OIIO::TypeDesc::UINT16 ? 16
                                                          : 0;
  const size_t count = static_cast<size_t>(num_pixels) * read_channels;
  std::vector<float> values(count);
  bool ok = false;
  if (table_bits == 8) {
    std::vector<uint8_t> raw(count);
    ok = input->read_image(0, 0, 0, read_channels, OIIO::TypeDesc::UINT8, raw.data());
    const std::vector<float>& table = DecodeTable(8);
    for (size_t i = 0; i < count; ++i) values[i] = table[raw[i]];
  } else if (table_bits == 16) {
    std::vector<uint16_t> raw(count);
    ok = input->read_image(0, 0, 0, read_channels, OIIO::TypeDesc::UINT16, raw.data());
    const std::vector<float>& table = DecodeTable(16);
    for (size_t i = 0; i < count; ++i) values[i] = table[raw[i]];
  } else {
    ok = input->read_image(0, 0, 0, read_channels, OIIO::TypeDesc::FLOAT, values.data());
    if (decode_srgb) {
      for (float& v : values) v = SrgbToLinear(v);
    }
  }
  if (!ok || input->has_error()) {
    std::string detail = input->geterror();
    if (detail.empty()) detail = OiioError();
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": the header is readable but the pixels are not (", detail,
                     "); the file is probably truncated or corrupt: upload or export it again"));
  }
  input->close();

  FloatImage image = FloatImage::Filled(spec.width, spec.height, 3);
  if (read_channels == 3) {
    image.pixels = std::move(values);
  } else {
    for (size_t i = 0; i < static_cast<size_t>(num_pixels); ++i) {
      image.pixels[3 * i] = image.pixels[3 * i + 1] = image.pixels[3 * i + 2] = values[i];
    }
  }
  if (options.apply_exif_orientation && file_exif.orientation != 1) {
    if (file_exif.orientation >= 1 && file_exif.orientation <= 8) {
      absl::StatusOr<FloatImage> upright = ApplyOrientation(image, file_exif.orientation);
      if (!upright.ok()) return WithPath(path, upright.status());
      image = *std::move(upright);
    }
    file_exif.orientation = 1;  // the returned pixels are upright
  }
  if (exif) *exif = std::move(file_exif);
  return image;
}

absl::Status WriteImage(const std::string& path, const FloatImage& linear,
                        const WriteOptions& options) {
  if (absl::Status valid = linear.Validate(); !valid.ok()) return WithPath(path, valid);
  if (linear.empty() || linear.channels > 4) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": cannot write a ", linear.width, " x ", linear.height, " image with ",
                     linear.channels, " channels; need at least 1 x 1 pixels and 1-4 channels"));
  }
  const std::string extension = absl::AsciiStrToLower(fs::path(path).extension().string());
  std::string format;
  if (extension == ".jpg" || extension == ".jpeg") {
    format = "jpeg";
  } else if (extension == ".png") {
    format = "png";
  } else if (extension == ".exr") {
    format = "openexr";
  } else if (extension == ".tif" || extension == ".tiff") {
    format = "tiff";
  } else if (extension == ".hdr") {
    format = "hdr";
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": extension \"", extension,
                     "\" picks no format; use .jpg, .jpeg, .png, .exr, .tif, .tiff or .hdr"));
  }
  if (options.jpeg_quality < 1 || options.jpeg_quality > 100) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": jpeg_quality must be 1-100, got ", options.jpeg_quality));
  }
  const fs::path parent = fs::path(path).parent_path();
  std::error_code error;
  if (!parent.empty() && !fs::is_directory(parent, error)) {
    return absl::NotFoundError(
        absl::StrCat(path, ": directory ", parent.string(), " does not exist; create it first"));
  }

  const bool eight_bit = format == "jpeg" || format == "png";
  const bool has_alpha = linear.channels == 2 || linear.channels == 4;
  // JPEG holds no alpha; HDR holds exactly RGB.
  int out_channels = linear.channels;
  if (format == "jpeg" && has_alpha) out_channels -= 1;
  if (format == "hdr" && linear.channels != 3) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": HDR (RGBE) files hold 3 channels, the image has ", linear.channels,
                     "; write .exr instead"));
  }
  const OIIO::TypeDesc type = eight_bit                                 ? OIIO::TypeDesc::UINT8
                              : format == "openexr" && options.exr_half ? OIIO::TypeDesc::HALF
                                                                        : OIIO::TypeDesc::FLOAT;
  OIIO::ImageSpec spec(linear.width, linear.height, out_channels, type);
  if (out_channels == 1) spec.channelnames = {"Y"};
  if (out_channels == 2) spec.channelnames = {"Y", "A"};
  spec.alpha_channel = out_channels == 2 ? 1 : out_channels == 4 ? 3 : -1;
  spec.attribute("oiio:ColorSpace", eight_bit ? "sRGB" : "Linear");
  spec.attribute("oiio:dither", 0);
  spec.attribute("oiio:UnassociatedAlpha", 1);  // our alpha is straight: store colour as given
  if (format == "jpeg") {
    spec.attribute("Compression", absl::StrCat("jpeg:", options.jpeg_quality));
  } else if (format == "openexr") {
    spec.attribute("compression", "zip");
  } else if (format == "tiff") {
    spec.attribute("Compression", "zip");
  }
  std::string exif_payload;
  if (options.exif) {
    if (format == "jpeg") {
      absl::StatusOr<std::string> payload = BuildExifPayload(*options.exif);
      if (!payload.ok()) return WithPath(path, payload.status());
      exif_payload = *std::move(payload);
    } else {
      SetOiioExif(*options.exif, &spec);
    }
  }

  // Pixels in the stored type, dropping JPEG's alpha.
  const size_t num_pixels = linear.NumPixels();
  std::vector<uint8_t> bytes;
  std::vector<float> floats;
  const int alpha_index = linear.channels == 2 ? 1 : linear.channels == 4 ? 3 : -1;
  if (eight_bit) {
    bytes.resize(num_pixels * out_channels);
    for (size_t i = 0; i < num_pixels; ++i) {
      for (int c = 0; c < out_channels; ++c) {
        const float v = linear.pixels[i * linear.channels + c];
        bytes[i * out_channels + c] = Quantize(c == alpha_index ? v : LinearToSrgb(v));
      }
    }
  } else {
    floats = linear.pixels;
  }

  static std::atomic<int> counter{0};
  const std::string temp_path =
      absl::StrCat(path, ".tmp-", getpid(), "-", counter.fetch_add(1), extension);
  auto fail = [&](const std::string& what) {
    fs::remove(temp_path, error);
    return absl::InternalError(absl::StrCat(path, ": ", what));
  };
  std::unique_ptr<OIIO::ImageOutput> output = OIIO::ImageOutput::create(format);
  if (!output) return fail(absl::StrCat("no OpenImageIO writer for ", format, ": ", OiioError()));
  if (!output->open(temp_path, spec)) {
    fs::remove(temp_path, error);
    return absl::PermissionDeniedError(
        absl::StrCat(path, ": cannot create the file (", output->geterror(),
                     "); check that the directory is writable and the disk is not full"));
  }
  const bool wrote = eight_bit ? output->write_image(OIIO::TypeDesc::UINT8, bytes.data())
                               : output->write_image(OIIO::TypeDesc::FLOAT, floats.data());
  if (!wrote || !output->close()) {
    return fail(
        absl::StrCat("writing pixels failed (", output->geterror(), "); check free disk space"));
  }
  output.reset();

  if (!exif_payload.empty()) {
    absl::StatusOr<std::string> jpeg = ReadWholeFile(temp_path);
    if (!jpeg.ok()) return fail(std::string(jpeg.status().message()));
    absl::StatusOr<std::string> spliced = SpliceExif(*jpeg, exif_payload);
    if (!spliced.ok()) return fail(std::string(spliced.status().message()));
    std::ofstream out(temp_path, std::ios::binary | std::ios::trunc);
    out.write(spliced->data(), static_cast<std::streamsize>(spliced->size()));
    out.close();
    if (!out) return fail("writing the EXIF block failed; check free disk space");
  }
  fs::rename(temp_path, path, error);
  if (error)
    return fail(absl::StrCat("cannot move the written file into place: ", error.message()));
  return absl::OkStatus();
}

}  // namespace svbrdf::common
