#include "common/formats/colmap_model.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>
#include <set>
#include <system_error>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"
#include "common/status/status_macros.h"

namespace svbrdf::common {
namespace {

namespace fs = std::filesystem;

static_assert(std::endian::native == std::endian::little,
              "COLMAP binary models are little-endian; add byte swapping for this platform");

// COLMAP 3.8's camera models (src/base/camera_models.h): name, model_id, number of params.
struct ColmapModelInfo {
  const char* name;
  int id;
  int num_params;
};
constexpr ColmapModelInfo kColmapModels[] = {{"SIMPLE_PINHOLE", 0, 3},
                                             {"PINHOLE", 1, 4},
                                             {"SIMPLE_RADIAL", 2, 4},
                                             {"RADIAL", 3, 5},
                                             {"OPENCV", 4, 8},
                                             {"OPENCV_FISHEYE", 5, 8},
                                             {"FULL_OPENCV", 6, 12},
                                             {"FOV", 7, 5},
                                             {"SIMPLE_RADIAL_FISHEYE", 8, 4},
                                             {"RADIAL_FISHEYE", 9, 5},
                                             {"THIN_PRISM_FISHEYE", 10, 12}};

const ColmapModelInfo* FindModel(absl::string_view name) {
  for (const ColmapModelInfo& info : kColmapModels) {
    if (name == info.name) return &info;
  }
  return nullptr;
}
const ColmapModelInfo* FindModel(int id) {
  for (const ColmapModelInfo& info : kColmapModels) {
    if (id == info.id) return &info;
  }
  return nullptr;
}

// A Camera from COLMAP's description, converting the models that have an exact equivalent
// among ours. Messages carry no location; callers prefix it.
absl::StatusOr<Camera> MakeCamera(int64_t camera_id, const std::string& model_name, int64_t width,
                                  int64_t height, std::vector<double> params) {
  const ColmapModelInfo* info = FindModel(model_name);
  if (!info) {
    return absl::InvalidArgumentError(
        absl::StrCat("unknown camera model \"", model_name, "\" (not a COLMAP 3.8 model name)"));
  }
  if (static_cast<int>(params.size()) != info->num_params) {
    return absl::InvalidArgumentError(absl::StrCat("camera model ", model_name, " takes ",
                                                   info->num_params, " parameters, got ",
                                                   params.size()));
  }
  constexpr int64_t kMaxInt = std::numeric_limits<int>::max();
  if (camera_id < 0 || camera_id > kMaxInt || width < 0 || width > kMaxInt || height < 0 ||
      height > kMaxInt) {
    return absl::InvalidArgumentError(absl::StrCat("camera id ", camera_id, " or size ", width,
                                                   " x ", height, " is out of range"));
  }
  Camera camera;
  camera.camera_id = static_cast<int>(camera_id);
  camera.width = static_cast<int>(width);
  camera.height = static_cast<int>(height);
  const std::string name = info->name;
  if (name == "PINHOLE" || name == "SIMPLE_RADIAL" || name == "OPENCV") {
    camera.model = *CameraModelFromName(name);
    camera.params = std::move(params);
  } else if (name == "SIMPLE_PINHOLE") {  // f, cx, cy
    camera.model = CameraModel::kPinhole;
    camera.params = {params[0], params[0], params[1], params[2]};
  } else if (name == "RADIAL") {  // f, cx, cy, k1, k2
    camera.model = CameraModel::kOpenCV;
    camera.params = {params[0], params[0], params[1], params[2], params[3], params[4], 0.0, 0.0};
  } else {
    return absl::InvalidArgumentError(absl::StrCat(
        "camera model ", name,
        " is not supported (PINHOLE, SIMPLE_RADIAL, OPENCV, and SIMPLE_PINHOLE / RADIAL "
        "converted to those, are); re-run COLMAP's feature_extractor with "
        "--ImageReader.camera_model OPENCV (or SIMPLE_RADIAL)"));
  }
  if (absl::Status valid = camera.Validate(); !valid.ok()) return valid;
  return camera;
}

// Quaternion from file values, normalised if it is off unit length by more than rounding.
absl::StatusOr<Eigen::Quaterniond> MakeRotation(double w, double x, double y, double z) {
  Eigen::Quaterniond q(w, x, y, z);
  const double norm = q.norm();
  if (!(norm > 1e-6) || !std::isfinite(norm)) {
    return absl::InvalidArgumentError(absl::StrCat("quaternion (", w, ", ", x, ", ", y, ", ", z,
                                                   ") is not a rotation (norm ", norm, ")"));
  }
  if (std::abs(norm - 1.0) > 1e-12) q.coeffs() /= norm;
  return q;
}

absl::StatusOr<std::string> ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::error_code error;
    if (!fs::exists(path, error)) {
      return absl::NotFoundError(absl::StrCat(path.string(), ": no such file"));
    }
    return absl::PermissionDeniedError(
        absl::StrCat(path.string(), ": cannot open for reading; check its permissions"));
  }
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

absl::Status WriteFileAtomically(const fs::path& path, const std::string& content) {
  static std::atomic<int> counter{0};
  const fs::path temp = absl::StrCat(path.string(), ".tmp-", getpid(), "-", counter.fetch_add(1));
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.close();
    if (!out) {
      std::error_code ignored;
      fs::remove(temp, ignored);
      return absl::InternalError(absl::StrCat(
          path.string(), ": writing failed; check that the directory is writable and not full"));
    }
  }
  std::error_code error;
  fs::rename(temp, path, error);
  if (error) {
    fs::remove(temp, error);
    return absl::InternalError(
        absl::StrCat(path.string(), ": cannot move the written file into place"));
  }
  return absl::OkStatus();
}

// Shortest decimal that parses back to exactly `value`.
std::string FormatDouble(double value) {
  char buffer[32];
  const std::to_chars_result result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

bool ParseDouble(absl::string_view token, double* value) {
  const char* end = token.data() + token.size();
  const std::from_chars_result result = std::from_chars(token.data(), end, *value);
  return result.ec == std::errc() && result.ptr == end;
}

bool ParseInt(absl::string_view token, int64_t* value) {
  const char* end = token.data() + token.size();
  const std::from_chars_result result = std::from_chars(token.data(), end, *value);
  return result.ec == std::errc() && result.ptr == end;
}

// ---------------------------------------------------------------------------------------------
// Text.

// Lines of one text file, with the file name and 1-based line number for messages.
class TextFile {
 public:
  TextFile(std::string name, std::string content)
      : name_(std::move(name)), content_(std::move(content)) {}

  // The next line (without '\n' or '\r'); false at the end.
  bool NextLine(absl::string_view* line) {
    if (pos_ >= content_.size()) return false;
    size_t end = content_.find('\n', pos_);
    if (end == std::string::npos) end = content_.size();
    *line = absl::string_view(content_).substr(pos_, end - pos_);
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    pos_ = end + 1;
    ++line_number_;
    return true;
  }
  // The next line that is neither blank nor a '#' comment.
  bool NextDataLine(absl::string_view* line) {
    while (NextLine(line)) {
      const absl::string_view stripped = absl::StripAsciiWhitespace(*line);
      if (!stripped.empty() && stripped.front() != '#') {
        *line = stripped;
        return true;
      }
    }
    return false;
  }
  template <typename... Args>
  absl::Status Error(const Args&... args) const {
    return absl::InvalidArgumentError(absl::StrCat(name_, ":", line_number_, ": ", args...));
  }
  absl::Status Error(const absl::Status& status) const {
    return absl::Status(status.code(),
                        absl::StrCat(name_, ":", line_number_, ": ", status.message()));
  }

 private:
  std::string name_;
  std::string content_;
  size_t pos_ = 0;
  int line_number_ = 0;
};

std::vector<absl::string_view> Tokens(absl::string_view line) {
  return absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
}

absl::Status ParseCamerasText(TextFile& file, SparseModel* model) {
  absl::string_view line;
  while (file.NextDataLine(&line)) {
    const std::vector<absl::string_view> tokens = Tokens(line);
    if (tokens.size() < 4) {
      return file.Error("expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[], got \"", line, "\"");
    }
    int64_t camera_id = 0, width = 0, height = 0;
    if (!ParseInt(tokens[0], &camera_id)) {
      return file.Error("CAMERA_ID \"", tokens[0], "\" is not an integer");
    }
    if (!ParseInt(tokens[2], &width) || !ParseInt(tokens[3], &height)) {
      return file.Error("WIDTH and HEIGHT must be integers, got \"", tokens[2], "\" and \"",
                        tokens[3], "\"");
    }
    std::vector<double> params(tokens.size() - 4);
    for (size_t i = 4; i < tokens.size(); ++i) {
      if (!ParseDouble(tokens[i], &params[i - 4])) {
        return file.Error("camera parameter ", i - 3, " \"", tokens[i], "\" is not a number");
      }
    }
    absl::StatusOr<Camera> camera =
        MakeCamera(camera_id, std::string(tokens[1]), width, height, std::move(params));
    if (!camera.ok()) return file.Error(camera.status());
    if (!model->cameras.emplace(camera->camera_id, *camera).second) {
      return file.Error("camera ", camera_id, " is listed twice");
    }
  }
  return absl::OkStatus();
}

absl::Status ParseImagesText(TextFile& file, SparseModel* model) {
  absl::string_view line;
  while (file.NextDataLine(&line)) {
    const std::vector<absl::string_view> tokens = Tokens(line);
    if (tokens.size() < 10) {
      return file.Error("expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, got \"", line,
                        "\"");
    }
    int64_t image_id = 0, camera_id = 0;
    if (!ParseInt(tokens[0], &image_id) || image_id < 0 ||
        image_id > std::numeric_limits<int>::max()) {
      return file.Error("IMAGE_ID \"", tokens[0], "\" is not a non-negative 32-bit integer");
    }
    double pose[7];
    for (int i = 0; i < 7; ++i) {
      if (!ParseDouble(tokens[1 + i], &pose[i])) {
        return file.Error("pose value ", i + 1, " (QW QX QY QZ TX TY TZ) \"", tokens[1 + i],
                          "\" is not a number");
      }
    }
    if (!ParseInt(tokens[8], &camera_id)) {
      return file.Error("CAMERA_ID \"", tokens[8], "\" is not an integer");
    }
    if (!model->cameras.contains(static_cast<int>(camera_id))) {
      return file.Error("image ", image_id, " uses camera ", camera_id,
                        ", which cameras.txt does not list");
    }
    Image image;
    image.image_id = static_cast<int>(image_id);
    image.camera_id = static_cast<int>(camera_id);
    absl::StatusOr<Eigen::Quaterniond> rotation = MakeRotation(pose[0], pose[1], pose[2], pose[3]);
    if (!rotation.ok()) return file.Error(rotation.status());
    image.cam_from_world.rotation = *rotation;
    image.cam_from_world.translation = Eigen::Vector3d(pose[4], pose[5], pose[6]);
    // NAME is the rest of the line, so names with spaces written by other tools survive.
    const size_t name_start = tokens[9].data() - line.data();
    image.name = std::string(absl::StripAsciiWhitespace(line.substr(name_start)));
    if (model->images.contains(image.image_id)) {
      return file.Error("image ", image_id, " is listed twice");
    }

    // The POINTS2D line always follows, possibly empty (COLMAP writes two lines per image).
    absl::string_view points_line;
    std::vector<Eigen::Vector2d> points;
    if (file.NextLine(&points_line)) {
      const std::vector<absl::string_view> values = Tokens(points_line);
      if (values.size() % 3 != 0) {
        return file.Error("POINTS2D line of image ", image_id, " holds ", values.size(),
                          " values, not a multiple of 3 (X Y POINT3D_ID)");
      }
      points.reserve(values.size() / 3);
      for (size_t i = 0; i < values.size(); i += 3) {
        double x = 0.0, y = 0.0;
        int64_t point3d_id = 0;
        if (!ParseDouble(values[i], &x) || !ParseDouble(values[i + 1], &y) ||
            !ParseInt(values[i + 2], &point3d_id)) {
          return file.Error("2D point ", i / 3, " of image ", image_id, " (\"", values[i], " ",
                            values[i + 1], " ", values[i + 2], "\") is not X Y POINT3D_ID numbers");
        }
        points.emplace_back(x, y);
      }
    }
    if (!points.empty()) model->points2d[image.image_id] = std::move(points);
    model->images.emplace(image.image_id, std::move(image));
  }
  return absl::OkStatus();
}

// Checks a track element against the images and their 2D points; message without location.
absl::Status CheckTrackElement(const SparseModel& model, int64_t point3d_id, int64_t image_id,
                               int64_t point2d_idx) {
  if (image_id < 0 || image_id > std::numeric_limits<int>::max() ||
      !model.images.contains(static_cast<int>(image_id))) {
    return absl::InvalidArgumentError(absl::StrCat("point ", point3d_id, " is observed in image ",
                                                   image_id, ", which is not in the model"));
  }
  const auto points = model.points2d.find(static_cast<int>(image_id));
  const int64_t count = points == model.points2d.end() ? -1 : points->second.size();
  if (point2d_idx < 0 || point2d_idx > std::numeric_limits<int>::max() ||
      (count >= 0 && point2d_idx >= count)) {
    return absl::InvalidArgumentError(
        absl::StrCat("point ", point3d_id, " refers to 2D point ", point2d_idx, " of image ",
                     image_id, ", which has ", std::max<int64_t>(count, 0), " 2D points"));
  }
  return absl::OkStatus();
}

absl::Status ParsePoints3DText(TextFile& file, SparseModel* model) {
  absl::string_view line;
  std::set<int64_t> ids;
  while (file.NextDataLine(&line)) {
    const std::vector<absl::string_view> tokens = Tokens(line);
    if (tokens.size() < 8 || (tokens.size() - 8) % 2 != 0) {
      return file.Error(
          "expected POINT3D_ID X Y Z R G B ERROR then (IMAGE_ID POINT2D_IDX) "
          "pairs, got ",
          tokens.size(), " values");
    }
    Point3D point;
    int64_t rgb[3];
    if (!ParseInt(tokens[0], &point.point3d_id)) {
      return file.Error("POINT3D_ID \"", tokens[0], "\" is not an integer");
    }
    for (int i = 0; i < 3; ++i) {
      if (!ParseDouble(tokens[1 + i], &point.xyz[i])) {
        return file.Error("coordinate \"", tokens[1 + i], "\" of point ", point.point3d_id,
                          " is not a number");
      }
      if (!ParseInt(tokens[4 + i], &rgb[i]) || rgb[i] < 0 || rgb[i] > 255) {
        return file.Error("colour \"", tokens[4 + i], "\" of point ", point.point3d_id,
                          " is not an integer 0-255");
      }
      point.rgb[i] = static_cast<int>(rgb[i]);
    }
    if (!ParseDouble(tokens[7], &point.error)) {
      return file.Error("ERROR \"", tokens[7], "\" of point ", point.point3d_id,
                        " is not a number");
    }
    for (size_t i = 8; i < tokens.size(); i += 2) {
      int64_t image_id = 0, point2d_idx = 0;
      if (!ParseInt(tokens[i], &image_id) || !ParseInt(tokens[i + 1], &point2d_idx)) {
        return file.Error("track element \"", tokens[i], " ", tokens[i + 1], "\" of point ",
                          point.point3d_id, " is not IMAGE_ID POINT2D_IDX integers");
      }
      if (absl::Status ok = CheckTrackElement(*model, point.point3d_id, image_id, point2d_idx);
          !ok.ok()) {
        return file.Error(ok);
      }
      point.track.emplace_back(static_cast<int>(image_id), static_cast<int>(point2d_idx));
    }
    if (!ids.insert(point.point3d_id).second) {
      return file.Error("point ", point.point3d_id, " is listed twice");
    }
    model->points3d.push_back(std::move(point));
  }
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------------
// Binary.

class BinaryFile {
 public:
  BinaryFile(std::string name, std::string content)
      : name_(std::move(name)), content_(std::move(content)) {}

  template <typename T>
  bool Read(T* value) {
    if (content_.size() - pos_ < sizeof(T)) return false;
    std::memcpy(value, content_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool ReadString(std::string* value) {  // NUL-terminated
    const size_t end = content_.find('\0', pos_);
    if (end == std::string::npos) return false;
    *value = content_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return true;
  }
  // Whether `count` records of at least `min_bytes` each can still follow (guards reserve()).
  bool CanHold(uint64_t count, size_t min_bytes) const {
    return count <= (content_.size() - pos_) / min_bytes;
  }
  bool AtEnd() const { return pos_ == content_.size(); }

  template <typename... Args>
  absl::Status Error(const Args&... args) const {
    return absl::InvalidArgumentError(
        absl::StrCat(name_, ": at byte ", pos_, ": ", args...,
                     "; the file is truncated or not a COLMAP 3.8 binary model: re-export it with "
                     "colmap model_converter"));
  }
  absl::Status Error(const absl::Status& status) const {
    return absl::Status(status.code(),
                        absl::StrCat(name_, ": at byte ", pos_, ": ", status.message()));
  }

 private:
  std::string name_;
  std::string content_;
  size_t pos_ = 0;
};

absl::Status ParseCamerasBinary(BinaryFile& file, SparseModel* model) {
  uint64_t count = 0;
  if (!file.Read(&count) || !file.CanHold(count, 24)) return file.Error("bad camera count");
  for (uint64_t n = 0; n < count; ++n) {
    uint32_t camera_id = 0;
    int32_t model_id = 0;
    uint64_t width = 0, height = 0;
    if (!file.Read(&camera_id) || !file.Read(&model_id) || !file.Read(&width) ||
        !file.Read(&height)) {
      return file.Error("camera ", n + 1, " of ", count, " is cut short");
    }
    const ColmapModelInfo* info = FindModel(model_id);
    if (!info) return file.Error("camera ", camera_id, " has unknown model id ", model_id);
    std::vector<double> params(info->num_params);
    for (double& p : params) {
      if (!file.Read(&p)) return file.Error("parameters of camera ", camera_id, " are cut short");
    }
    absl::StatusOr<Camera> camera = MakeCamera(
        camera_id, info->name, static_cast<int64_t>(std::min<uint64_t>(width, INT64_MAX)),
        static_cast<int64_t>(std::min<uint64_t>(height, INT64_MAX)), std::move(params));
    if (!camera.ok()) return file.Error(camera.status());
    if (!model->cameras.emplace(camera->camera_id, *camera).second) {
      return file.Error("camera ", camera_id, " is listed twice");
    }
  }
  if (!file.AtEnd()) return file.Error("unexpected bytes after ", count, " cameras");
  return absl::OkStatus();
}

absl::Status ParseImagesBinary(BinaryFile& file, SparseModel* model) {
  uint64_t count = 0;
  if (!file.Read(&count) || !file.CanHold(count, 73)) return file.Error("bad image count");
  for (uint64_t n = 0; n < count; ++n) {
    uint32_t image_id = 0, camera_id = 0;
    double pose[7];
    Image image;
    bool ok = file.Read(&image_id);
    for (double& v : pose) ok = ok && file.Read(&v);
    ok = ok && file.Read(&camera_id) && file.ReadString(&image.name);
    uint64_t num_points = 0;
    ok = ok && file.Read(&num_points);
    if (!ok || !file.CanHold(num_points, 24)) {
      return file.Error("image ", n + 1, " of ", count, " is cut short");
    }
    if (image_id > static_cast<uint32_t>(std::numeric_limits<int>::max()) ||
        !model->cameras.contains(static_cast<int>(camera_id))) {
      return file.Error("image ", image_id, " uses camera ", camera_id,
                        ", which cameras.bin does not hold");
    }
    image.image_id = static_cast<int>(image_id);
    image.camera_id = static_cast<int>(camera_id);
    absl::StatusOr<Eigen::Quaterniond> rotation = MakeRotation(pose[0], pose[1], pose[2], pose[3]);
    if (!rotation.ok()) return file.Error(rotation.status());
    image.cam_from_world.rotation = *rotation;
    image.cam_from_world.translation = Eigen::Vector3d(pose[4], pose[5], pose[6]);
    std::vector<Eigen::Vector2d> points(num_points);
    for (Eigen::Vector2d& point : points) {
      uint64_t point3d_id = 0;
      if (!file.Read(&point.x()) || !file.Read(&point.y()) || !file.Read(&point3d_id)) {
        return file.Error("2D points of image ", image_id, " are cut short");
      }
    }
    if (model->images.contains(image.image_id)) {
      return file.Error("image ", image_id, " is listed twice");
    }
    if (!points.empty()) model->points2d[image.image_id] = std::move(points);
    model->images.emplace(image.image_id, std::move(image));
  }
  if (!file.AtEnd()) return file.Error("unexpected bytes after ", count, " images");
  return absl::OkStatus();
}

absl::Status ParsePoints3DBinary(BinaryFile& file, SparseModel* model) {
  uint64_t count = 0;
  if (!file.Read(&count) || !file.CanHold(count, 51)) return file.Error("bad point count");
  model->points3d.reserve(count);
  std::set<int64_t> ids;
  for (uint64_t n = 0; n < count; ++n) {
    Point3D point;
    uint64_t id = 0, track_length = 0;
    uint8_t rgb[3];
    bool ok = file.Read(&id);
    for (int i = 0; i < 3; ++i) ok = ok && file.Read(&point.xyz[i]);
    for (uint8_t& c : rgb) ok = ok && file.Read(&c);
    ok = ok && file.Read(&point.error) && file.Read(&track_length);
    if (!ok || !file.CanHold(track_length, 8)) {
      return file.Error("point ", n + 1, " of ", count, " is cut short");
    }
    point.point3d_id = static_cast<int64_t>(id);
    point.rgb = Eigen::Vector3i(rgb[0], rgb[1], rgb[2]);
    point.track.reserve(track_length);
    for (uint64_t t = 0; t < track_length; ++t) {
      uint32_t image_id = 0, point2d_idx = 0;
      if (!file.Read(&image_id) || !file.Read(&point2d_idx)) {
        return file.Error("track of point ", point.point3d_id, " is cut short");
      }
      if (absl::Status valid = CheckTrackElement(*model, point.point3d_id, image_id, point2d_idx);
          !valid.ok()) {
        return file.Error(valid);
      }
      point.track.emplace_back(static_cast<int>(image_id), static_cast<int>(point2d_idx));
    }
    if (!ids.insert(point.point3d_id).second) {
      return file.Error("point ", point.point3d_id, " is listed twice");
    }
    model->points3d.push_back(std::move(point));
  }
  if (!file.AtEnd()) return file.Error("unexpected bytes after ", count, " points");
  return absl::OkStatus();
}

}  // namespace

const Image* SparseModel::FindImageByName(const std::string& name) const {
  for (const auto& [id, image] : images) {
    if (image.name == name) return &image;
  }
  return nullptr;
}

absl::Status SparseModel::Validate() const {
  for (const auto& [id, camera] : cameras) {
    if (id != camera.camera_id) {
      return absl::InvalidArgumentError(
          absl::StrCat("cameras[", id, "] holds camera_id ", camera.camera_id));
    }
    if (absl::Status valid = camera.Validate(); !valid.ok()) return valid;
  }
  for (const auto& [id, image] : images) {
    if (id != image.image_id) {
      return absl::InvalidArgumentError(
          absl::StrCat("images[", id, "] holds image_id ", image.image_id));
    }
    if (!cameras.contains(image.camera_id)) {
      return absl::InvalidArgumentError(absl::StrCat("image ", id, " (", image.name,
                                                     ") uses camera ", image.camera_id,
                                                     ", which the model does not hold"));
    }
    if (image.name.empty() || std::any_of(image.name.begin(), image.name.end(),
                                          [](unsigned char c) { return absl::ascii_isspace(c); })) {
      return absl::InvalidArgumentError(
          absl::StrCat("image ", id, " has name \"", image.name,
                       "\"; COLMAP needs a non-empty name without spaces: rename the photo"));
    }
    if (!std::isfinite(image.cam_from_world.rotation.norm()) ||
        std::abs(image.cam_from_world.rotation.norm() - 1.0) > 1e-6 ||
        !image.cam_from_world.translation.allFinite()) {
      return absl::InvalidArgumentError(
          absl::StrCat("image ", id, " (", image.name,
                       "): cam_from_world is not a finite rigid transform "
                       "(rotation must be a unit quaternion)"));
    }
  }
  for (const auto& [id, points] : points2d) {
    if (!images.contains(id)) {
      return absl::InvalidArgumentError(
          absl::StrCat("points2d holds image ", id, ", which is not in images"));
    }
  }
  std::set<int64_t> ids;
  std::map<std::pair<int, int>, int64_t> owner;
  for (const Point3D& point : points3d) {
    if (!ids.insert(point.point3d_id).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("point3d_id ", point.point3d_id, " is used twice"));
    }
    if ((point.rgb.array() < 0).any() || (point.rgb.array() > 255).any()) {
      return absl::InvalidArgumentError(
          absl::StrCat("point ", point.point3d_id, ": rgb must be 0-255 per channel"));
    }
    for (const auto& [image_id, idx] : point.track) {
      if (absl::Status ok = CheckTrackElement(*this, point.point3d_id, image_id, idx); !ok.ok()) {
        return ok;
      }
      const auto [it, inserted] = owner.emplace(std::pair{image_id, idx}, point.point3d_id);
      if (!inserted) {
        return absl::InvalidArgumentError(absl::StrCat("2D point ", idx, " of image ", image_id,
                                                       " is in the tracks of points ", it->second,
                                                       " and ", point.point3d_id));
      }
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<SparseModel> ReadColmapText(const std::string& dir) {
  SparseModel model;
  const fs::path root(dir);
  {
    absl::StatusOr<std::string> content = ReadFile(root / "cameras.txt");
    if (!content.ok()) return content.status();
    TextFile file((root / "cameras.txt").string(), *std::move(content));
    if (absl::Status ok = ParseCamerasText(file, &model); !ok.ok()) return ok;
  }
  {
    absl::StatusOr<std::string> content = ReadFile(root / "images.txt");
    if (!content.ok()) return content.status();
    TextFile file((root / "images.txt").string(), *std::move(content));
    if (absl::Status ok = ParseImagesText(file, &model); !ok.ok()) return ok;
  }
  std::error_code error;
  if (fs::exists(root / "points3D.txt", error)) {
    absl::StatusOr<std::string> content = ReadFile(root / "points3D.txt");
    if (!content.ok()) return content.status();
    TextFile file((root / "points3D.txt").string(), *std::move(content));
    if (absl::Status ok = ParsePoints3DText(file, &model); !ok.ok()) return ok;
  }
  // What each line allows is not all a model needs (e.g. an image name with a space parses as
  // the rest of its line): the whole must hold too.
  if (absl::Status valid = model.Validate(); !valid.ok()) return Annotate(valid, dir);
  return model;
}

absl::Status WriteColmapText(const std::string& dir, const SparseModel& model) {
  if (absl::Status valid = model.Validate(); !valid.ok()) {
    return absl::Status(
        valid.code(),
        absl::StrCat(dir, ": not writing an invalid COLMAP model: ", valid.message()));
  }
  const fs::path root(dir);
  std::error_code error;
  fs::create_directories(root, error);
  if (error) {
    return absl::PermissionDeniedError(
        absl::StrCat(dir, ": cannot create the directory (", error.message(), ")"));
  }

  std::string cameras = absl::StrCat("# Camera list with one line of data per camera:\n",
                                     "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n",
                                     "# Number of cameras: ", model.cameras.size(), "\n");
  for (const auto& [id, camera] : model.cameras) {
    absl::StrAppend(&cameras, id, " ", CameraModelName(camera.model), " ", camera.width, " ",
                    camera.height);
    for (double p : camera.params) absl::StrAppend(&cameras, " ", FormatDouble(p));
    cameras += "\n";
  }

  std::map<std::pair<int, int>, int64_t> point3d_of;  // (image_id, point2d_idx) -> point3d_id
  size_t observations = 0;
  for (const Point3D& point : model.points3d) {
    for (const auto& element : point.track) point3d_of[element] = point.point3d_id;
    observations += point.track.size();
  }
  const double mean_observations =
      model.images.empty() ? 0.0 : static_cast<double>(observations) / model.images.size();
  std::string images = absl::StrCat("# Image list with two lines of data per image:\n",
                                    "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n",
                                    "#   POINTS2D[] as (X, Y, POINT3D_ID)\n",
                                    "# Number of images: ", model.images.size(),
                                    ", mean observations per image: ", mean_observations, "\n");
  for (const auto& [id, image] : model.images) {
    const Eigen::Quaterniond& q = image.cam_from_world.rotation;
    const Eigen::Vector3d& t = image.cam_from_world.translation;
    absl::StrAppend(&images, id, " ", FormatDouble(q.w()), " ", FormatDouble(q.x()), " ",
                    FormatDouble(q.y()), " ", FormatDouble(q.z()), " ", FormatDouble(t.x()), " ",
                    FormatDouble(t.y()), " ", FormatDouble(t.z()), " ", image.camera_id, " ",
                    image.name, "\n");
    const auto points = model.points2d.find(id);
    if (points != model.points2d.end()) {
      for (size_t i = 0; i < points->second.size(); ++i) {
        const auto owner = point3d_of.find({id, static_cast<int>(i)});
        absl::StrAppend(&images, i == 0 ? "" : " ", FormatDouble(points->second[i].x()), " ",
                        FormatDouble(points->second[i].y()), " ",
                        owner == point3d_of.end() ? int64_t{-1} : owner->second);
      }
    }
    images += "\n";
  }

  const double mean_track =
      model.points3d.empty() ? 0.0 : static_cast<double>(observations) / model.points3d.size();
  std::string points3d = absl::StrCat(
      "# 3D point list with one line of data per point:\n",
      "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n",
      "# Number of points: ", model.points3d.size(), ", mean track length: ", mean_track, "\n");
  for (const Point3D& point : model.points3d) {
    absl::StrAppend(&points3d, point.point3d_id, " ", FormatDouble(point.xyz.x()), " ",
                    FormatDouble(point.xyz.y()), " ", FormatDouble(point.xyz.z()), " ",
                    point.rgb.x(), " ", point.rgb.y(), " ", point.rgb.z(), " ",
                    FormatDouble(point.error));
    for (const auto& [image_id, idx] : point.track) {
      absl::StrAppend(&points3d, " ", image_id, " ", idx);
    }
    points3d += "\n";
  }

  for (const auto& [name, content] :
       {std::pair{"cameras.txt", &cameras}, std::pair{"images.txt", &images},
        std::pair{"points3D.txt", &points3d}}) {
    if (absl::Status ok = WriteFileAtomically(root / name, *content); !ok.ok()) return ok;
  }
  return absl::OkStatus();
}

absl::StatusOr<SparseModel> ReadColmapBinary(const std::string& dir) {
  SparseModel model;
  const fs::path root(dir);
  using Parser = absl::Status (*)(BinaryFile&, SparseModel*);
  for (const auto& [name, parse] :
       {std::pair<const char*, Parser>{"cameras.bin", &ParseCamerasBinary},
        std::pair<const char*, Parser>{"images.bin", &ParseImagesBinary},
        std::pair<const char*, Parser>{"points3D.bin", &ParsePoints3DBinary}}) {
    absl::StatusOr<std::string> content = ReadFile(root / name);
    if (!content.ok()) return content.status();
    BinaryFile file((root / name).string(), *std::move(content));
    if (absl::Status ok = parse(file, &model); !ok.ok()) return ok;
  }
  if (absl::Status valid = model.Validate(); !valid.ok()) return Annotate(valid, dir);
  return model;
}

absl::StatusOr<SparseModel> ReadColmapModel(const std::string& dir) {
  const fs::path root(dir);
  std::error_code error;
  if (fs::exists(root / "cameras.bin", error)) return ReadColmapBinary(dir);
  if (fs::exists(root / "cameras.txt", error)) return ReadColmapText(dir);
  if (!fs::is_directory(root, error)) {
    return absl::NotFoundError(absl::StrCat(dir,
                                            ": no such directory; expected a COLMAP "
                                            "sparse model folder (e.g. sparse/0)"));
  }
  return absl::NotFoundError(absl::StrCat(
      dir,
      ": holds neither cameras.bin nor cameras.txt; expected a COLMAP sparse model "
      "(cameras, images, points3D as .bin or .txt), e.g. sparse/0 from colmap mapper"));
}

}  // namespace svbrdf::common
