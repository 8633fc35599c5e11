// Reading and writing image files (JPEG, PNG, TIFF, OpenEXR and whatever else OpenImageIO reads:
// HEIF/HEIC, WebP, camera RAW, ...) as linear float images, plus the EXIF fields the pipeline
// uses. This is the only part of the project that includes OpenImageIO; the pixel container is
// in common/image/float_image.h.
//
// Radiometry: integer pixel formats (8/16-bit JPEG, PNG, TIFF, ...) are taken as sRGB-encoded
// and decoded to linear with SrgbToLinear, unless the file declares a linear colour space
// (OIIO attribute oiio:ColorSpace containing "linear"); float and half formats (EXR, float TIFF,
// HDR) are already linear. On writing, JPEG and PNG get sRGB-encoded 8-bit values (rounded, no
// dithering); EXR, TIFF and HDR get linear floats.
//
// Thread-safe: every call opens its own file handles.
#pragma once

#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/image/float_image.h"

namespace svbrdf::common {

// The EXIF fields the pipeline uses (exposure s_k = exposure_time_s * iso / 100 / f_number^2,
// docs/FORMATS.md, "Radiometry"; focal length for the SfM prior). Absent tags stay empty.
struct ExifData {
  std::optional<double> exposure_time_s;    // ExposureTime (0x829A), seconds
  std::optional<double> f_number;           // FNumber (0x829D), dimensionless
  std::optional<double> iso;                // ISOSpeedRatings / PhotographicSensitivity (0x8827)
  std::optional<double> focal_length_mm;    // FocalLength (0x920A), real lens focal length, mm
  std::optional<double> focal_length_35mm;  // FocalLengthIn35mmFilm (0xA405), mm, 36 mm width
  std::optional<std::string> make;          // Make (0x010F)
  std::optional<std::string> model;         // Model (0x0110)
  int orientation = 1;                      // Orientation (0x0112), 1-8; 1 when absent
  // The sensor's pixel density: pixels of the image the camera recorded per
  // focal_plane_resolution_unit on the focal plane. With FocalLength it gives the focal length in
  // those pixels; a photo resized since has other pixels (see pixel_x_dimension).
  std::optional<double> focal_plane_x_resolution;  // FocalPlaneXResolution (0xA20E)
  std::optional<double> focal_plane_y_resolution;  // FocalPlaneYResolution (0xA20F)
  // FocalPlaneResolutionUnit (0xA210): 2 = inch, 3 = cm, 4 = mm (TIFF 6 and EXIF 2.3 define 2
  // and 3; 4 and 5 = um are extensions some cameras write); empty when absent (EXIF's default
  // is then inch).
  std::optional<int> focal_plane_resolution_unit;
  // PixelXDimension / PixelYDimension (0xA002 / 0xA003): the image size when the EXIF block was
  // written (mandatory in camera JPEGs); a resizing tool that copies EXIF verbatim leaves it at
  // the original size.
  std::optional<int> pixel_x_dimension;
  std::optional<int> pixel_y_dimension;
};

// What a file holds, from its header only (no pixel decoding).
struct ImageHeader {
  int width = 0;           // stored pixels, before any EXIF orientation
  int height = 0;          // stored pixels
  int channels = 0;        // as stored (ReadImage always returns 3)
  std::string format;      // OpenImageIO format name: "jpeg", "png", "tiff", "openexr", ...
  std::string pixel_type;  // stored sample type: "uint8", "uint16", "half", "float", ...
};
// Whether the header's encoding clips at white: integer pixels do; half, float and double
// pixels (EXR, float TIFF, HDR merges) hold values above 1 as measured.
bool ClipsAtWhite(const ImageHeader& header);

struct ReadImageOptions {
  // Rotate/mirror the pixels upright as EXIF Orientation asks (see ApplyOrientation); the
  // returned ExifData then says orientation 1. Off by default because COLMAP 3.8 works on the
  // stored pixels and ignores the tag: anything matched against a COLMAP model must keep them.
  bool apply_exif_orientation = false;
};

// Decodes the first subimage of `path` into a linear, 3-channel image (grey is copied to R, G,
// B; alpha and channels after the third are dropped). If `exif` is not null it receives the
// file's EXIF fields. Errors name the file and say what to do: NotFound for a missing file,
// InvalidArgument for an empty file, a file that is not a readable image (e.g. text named .jpg)
// or pixels that cannot be decoded (truncated), ResourceExhausted above 2^28 pixels.
absl::StatusOr<FloatImage> ReadImage(const std::string& path, ExifData* exif = nullptr,
                                     const ReadImageOptions& options = {});

// EXIF fields of `path`, reading only the header. Rational values come back as written when
// they are 1/N or have up to 7 significant digits (OpenImageIO hands them over as 32-bit
// floats; 1/N and the shortest decimal that gives the same float are recovered).
absl::StatusOr<ExifData> ReadExif(const std::string& path);

// Size and format of `path` without decoding pixels: cheap, for checking uploads.
absl::StatusOr<ImageHeader> ReadImageHeader(const std::string& path);

struct WriteOptions {
  int jpeg_quality = 92;  // 1-100
  // EXIF to embed. In JPEG every ExifData field is written as an EXIF APP1 block, rationals
  // exactly (1/N or a continued-fraction approximation to 1e-12 relative); iso and
  // focal_length_35mm are EXIF SHORTs, so they are rounded to integers in 0-65535; the pixel
  // dimensions are LONGs (1 to 2^31 - 1) and the resolution unit a SHORT (1-5). Other formats
  // get the fields as OpenImageIO metadata (float precision; PNG may drop them).
  std::optional<ExifData> exif;
  bool exr_half = false;  // EXR as 16-bit half instead of 32-bit float
};

// Writes `linear` (1-4 channels; 2 = grey + alpha, 4 = RGBA; alpha is not sRGB-encoded) to
// `path`, the extension choosing the format: .jpg/.jpeg (8-bit sRGB, alpha dropped), .png (8-bit
// sRGB), .exr (half or float), .tif/.tiff (32-bit float), .hdr (RGBE, 3 channels). Values are
// clamped to [0, 1] before 8-bit encoding; NaN becomes 0. The file appears atomically (written
// next to `path`, then renamed); the directory must exist.
absl::Status WriteImage(const std::string& path, const FloatImage& linear,
                        const WriteOptions& options = {});

}  // namespace svbrdf::common
