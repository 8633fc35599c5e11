#include "common/camera/camera.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace svbrdf::common {
namespace {

// Normalised image coordinates (u, v) = (x/z, y/z) to the distortion offset (du, dv), so that the
// distorted coordinates are (u + du, v + dv). `jacobian`, if not null, receives
// d(u + du, v + dv) / d(u, v). Formulas as in COLMAP's SimpleRadialCameraModel and
// OpenCVCameraModel (src/base/camera_models.h); PINHOLE has no distortion.
void Distortion(CameraModel model, const std::vector<double>& params, double u, double v,
                double* du, double* dv, Eigen::Matrix2d* jacobian) {
  switch (model) {
    case CameraModel::kPinhole:
      *du = 0.0;
      *dv = 0.0;
      if (jacobian) jacobian->setIdentity();
      return;
    case CameraModel::kSimpleRadial: {
      const double k = params[3];
      const double r2 = u * u + v * v;
      *du = u * k * r2;
      *dv = v * k * r2;
      if (jacobian) {
        // d(u k r2)/du = k r2 + 2 k u^2, d(u k r2)/dv = 2 k u v.
        (*jacobian)(0, 0) = 1.0 + k * r2 + 2.0 * k * u * u;
        (*jacobian)(0, 1) = 2.0 * k * u * v;
        (*jacobian)(1, 0) = 2.0 * k * u * v;
        (*jacobian)(1, 1) = 1.0 + k * r2 + 2.0 * k * v * v;
      }
      return;
    }
    case CameraModel::kOpenCV: {
      const double k1 = params[4];
      const double k2 = params[5];
      const double p1 = params[6];
      const double p2 = params[7];
      const double u2 = u * u;
      const double uv = u * v;
      const double v2 = v * v;
      const double r2 = u2 + v2;
      const double radial = k1 * r2 + k2 * r2 * r2;
      *du = u * radial + 2.0 * p1 * uv + p2 * (r2 + 2.0 * u2);
      *dv = v * radial + 2.0 * p2 * uv + p1 * (r2 + 2.0 * v2);
      if (jacobian) {
        const double dradial_dr2 = k1 + 2.0 * k2 * r2;
        // dr2/du = 2u, dr2/dv = 2v.
        (*jacobian)(0, 0) = 1.0 + radial + u * dradial_dr2 * 2.0 * u + 2.0 * p1 * v + 6.0 * p2 * u;
        (*jacobian)(0, 1) = u * dradial_dr2 * 2.0 * v + 2.0 * p1 * u + 2.0 * p2 * v;
        (*jacobian)(1, 0) = v * dradial_dr2 * 2.0 * u + 2.0 * p2 * v + 2.0 * p1 * u;
        (*jacobian)(1, 1) = 1.0 + radial + v * dradial_dr2 * 2.0 * v + 2.0 * p2 * u + 6.0 * p1 * v;
      }
      return;
    }
  }
}

// (fx, fy, cx, cy) of any supported model.
void FocalAndPrincipalPoint(const Camera& camera, double* fx, double* fy, double* cx, double* cy) {
  const std::vector<double>& p = camera.params;
  if (camera.model == CameraModel::kSimpleRadial) {
    *fx = *fy = p[0];
    *cx = p[1];
    *cy = p[2];
  } else {  // PINHOLE and OPENCV both start with fx, fy, cx, cy.
    *fx = p[0];
    *fy = p[1];
    *cx = p[2];
    *cy = p[3];
  }
}

// Solves (u, v) + Distortion(u, v) = (ud, vd) for (u, v) by Newton's method with the analytic
// Jacobian, starting from the distorted point (COLMAP's IterativeUndistortion uses the same
// iteration with a numerical Jacobian). Stops when the step is below 1e-12, or after 100
// iterations for distortion so strong that the mapping folds over.
Eigen::Vector2d Undistort(CameraModel model, const std::vector<double>& params, double ud,
                          double vd) {
  if (model == CameraModel::kPinhole) return Eigen::Vector2d(ud, vd);
  constexpr int kMaxIterations = 100;
  constexpr double kStepTolerance = 1e-12;
  const Eigen::Vector2d target(ud, vd);
  Eigen::Vector2d x = target;
  for (int i = 0; i < kMaxIterations; ++i) {
    double du = 0.0;
    double dv = 0.0;
    Eigen::Matrix2d jacobian = Eigen::Matrix2d::Identity();
    Distortion(model, params, x(0), x(1), &du, &dv, &jacobian);
    const Eigen::Vector2d residual = x + Eigen::Vector2d(du, dv) - target;
    const double det = jacobian.determinant();
    if (!(std::abs(det) > 1e-300)) break;  // singular Jacobian: keep the best estimate
    const Eigen::Vector2d step = jacobian.inverse() * residual;
    x -= step;
    if (!(step.squaredNorm() >= kStepTolerance * kStepTolerance)) break;  // also stops on NaN
  }
  return x;
}

const char* ParamNames(CameraModel model) {
  switch (model) {
    case CameraModel::kPinhole:
      return "fx, fy, cx, cy";
    case CameraModel::kSimpleRadial:
      return "f, cx, cy, k";
    case CameraModel::kOpenCV:
      return "fx, fy, cx, cy, k1, k2, p1, p2";
  }
  return "";
}

Eigen::Vector3d AnyPerpendicular(const Eigen::Vector3d& v) {
  // Cross with the world axis least aligned with v.
  Eigen::Index axis = 0;
  v.cwiseAbs().minCoeff(&axis);
  return v.cross(Eigen::Vector3d::Unit(axis)).normalized();
}

}  // namespace

std::string CameraModelName(CameraModel model) {
  switch (model) {
    case CameraModel::kPinhole:
      return "PINHOLE";
    case CameraModel::kSimpleRadial:
      return "SIMPLE_RADIAL";
    case CameraModel::kOpenCV:
      return "OPENCV";
  }
  return "UNKNOWN";
}

absl::StatusOr<CameraModel> CameraModelFromName(const std::string& name) {
  for (CameraModel model :
       {CameraModel::kPinhole, CameraModel::kSimpleRadial, CameraModel::kOpenCV}) {
    if (name == CameraModelName(model)) return model;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("unsupported camera model \"", name,
                   "\"; supported models are PINHOLE, SIMPLE_RADIAL and OPENCV (COLMAP names)"));
}

int NumCameraParams(CameraModel model) {
  switch (model) {
    case CameraModel::kPinhole:
      return 4;
    case CameraModel::kSimpleRadial:
      return 4;
    case CameraModel::kOpenCV:
      return 8;
  }
  return 0;
}

Eigen::Vector2d Camera::ImageFromCam(const Eigen::Vector3d& point_in_cam) const {
  double fx, fy, cx, cy;
  FocalAndPrincipalPoint(*this, &fx, &fy, &cx, &cy);
  const double u = point_in_cam.x() / point_in_cam.z();
  const double v = point_in_cam.y() / point_in_cam.z();
  double du = 0.0;
  double dv = 0.0;
  Distortion(model, params, u, v, &du, &dv, nullptr);
  return Eigen::Vector2d(fx * (u + du) + cx, fy * (v + dv) + cy);
}

Eigen::Vector3d Camera::CamRayFromImage(const Eigen::Vector2d& pixel) const {
  double fx, fy, cx, cy;
  FocalAndPrincipalPoint(*this, &fx, &fy, &cx, &cy);
  const Eigen::Vector2d uv = Undistort(model, params, (pixel.x() - cx) / fx, (pixel.y() - cy) / fy);
  return Eigen::Vector3d(uv.x(), uv.y(), 1.0).normalized();
}

double Camera::FocalLength() const {
  if (model == CameraModel::kSimpleRadial) return params[0];
  return 0.5 * (params[0] + params[1]);
}

absl::Status Camera::Validate() const {
  const std::string name = CameraModelName(model);
  const std::string what = absl::StrCat("camera ", camera_id, " (", name, ")");
  if (name == "UNKNOWN") {
    return absl::InvalidArgumentError(
        absl::StrCat("camera ", camera_id, ": model is not one of PINHOLE, SIMPLE_RADIAL, OPENCV"));
  }
  if (camera_id < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": camera_id must be >= 0, got ", camera_id));
  }
  if (width <= 0 || height <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": width and height must be positive pixel counts, got width=", width,
                     " height=", height));
  }
  const int expected = NumCameraParams(model);
  if (static_cast<int>(params.size()) != expected) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": params must hold ", expected,
                                                   " values (", ParamNames(model), "), got ",
                                                   params.size()));
  }
  for (size_t i = 0; i < params.size(); ++i) {
    if (!std::isfinite(params[i])) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": params[", i, "] is not finite (", params[i], ")"));
    }
  }
  double fx, fy, cx, cy;
  FocalAndPrincipalPoint(*this, &fx, &fy, &cx, &cy);
  if (fx <= 0.0 || fy <= 0.0) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": focal length must be positive (pixels), got fx=", fx, " fy=", fy));
  }
  return absl::OkStatus();
}

Camera Camera::Pinhole(int camera_id, int width, int height, double focal_px) {
  Camera camera;
  camera.camera_id = camera_id;
  camera.model = CameraModel::kPinhole;
  camera.width = width;
  camera.height = height;
  // Image centre in COLMAP's convention (top-left pixel centre at (0.5, 0.5)).
  camera.params = {focal_px, focal_px, 0.5 * width, 0.5 * height};
  return camera;
}

Camera ResizedCamera(const Camera& camera, int width, int height) {
  Camera out = camera;
  const double sx = static_cast<double>(width) / camera.width;
  const double sy = static_cast<double>(height) / camera.height;
  out.width = width;
  out.height = height;
  switch (camera.model) {
    case CameraModel::kPinhole:
    case CameraModel::kOpenCV:
      out.params[0] *= sx;
      out.params[1] *= sy;
      out.params[2] *= sx;
      out.params[3] *= sy;
      break;
    case CameraModel::kSimpleRadial:
      out.params[0] *= 0.5 * (sx + sy);
      out.params[1] *= sx;
      out.params[2] *= sy;
      break;
  }
  return out;
}

Camera DownscaledCamera(const Camera& camera, int factor) {
  if (factor <= 1) return camera;
  return ResizedCamera(camera, std::max(1, camera.width / factor),
                       std::max(1, camera.height / factor));
}

Camera DownscaledToWidth(const Camera& camera, int max_width) {
  if (camera.width <= max_width) return camera;
  const double height = camera.height * static_cast<double>(max_width) / camera.width;
  return ResizedCamera(camera, max_width, std::max(1, static_cast<int>(std::lround(height))));
}

Rigid3d Rigid3d::Inverse() const {
  Rigid3d inverse;
  inverse.rotation = rotation.conjugate();
  inverse.translation = -(inverse.rotation * translation);
  return inverse;
}

Eigen::Matrix3x4d Rigid3d::ToMatrix() const {
  Eigen::Matrix3x4d matrix;
  matrix.leftCols<3>() = rotation.toRotationMatrix();
  matrix.col(3) = translation;
  return matrix;
}

Rigid3d operator*(const Rigid3d& c_from_b, const Rigid3d& b_from_a) {
  Rigid3d c_from_a;
  c_from_a.rotation = (c_from_b.rotation * b_from_a.rotation).normalized();
  c_from_a.translation = c_from_b.rotation * b_from_a.translation + c_from_b.translation;
  return c_from_a;
}

Eigen::Vector3d Image::CenterInWorld() const {
  return cam_from_world.rotation.conjugate() * -cam_from_world.translation;
}

Eigen::Vector3d Image::ViewDirectionInWorld() const {
  return cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
}

// The camera's +z points from the eye to the target and its -y (image up) is `up_in_world` made
// perpendicular to +z. Then the camera turns by `roll_rad` about its own +z axis (right-hand
// rule, i.e. clockwise as seen from behind the camera), so the scene appears turned
// counter-clockwise in the image. Degenerate input has no error channel in this signature, so it
// gets a deterministic fallback: eye == target looks along world +z, and an up vector parallel to
// the viewing direction is replaced by some perpendicular one.
Rigid3d LookAt(const Eigen::Vector3d& eye_in_world, const Eigen::Vector3d& target_in_world,
               const Eigen::Vector3d& up_in_world, double roll_rad) {
  Eigen::Vector3d z = target_in_world - eye_in_world;
  const double z_norm = z.norm();
  z = z_norm > 0.0 ? Eigen::Vector3d(z / z_norm) : Eigen::Vector3d::UnitZ();
  Eigen::Vector3d up = up_in_world - up_in_world.dot(z) * z;
  const double up_norm = up.norm();
  const double kParallel = 1e-12 * std::max(1.0, up_in_world.norm());
  up = up_norm > kParallel ? Eigen::Vector3d(up / up_norm) : AnyPerpendicular(z);
  const Eigen::Vector3d y = -up;
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Matrix3d world_from_cam;
  world_from_cam << x, y, z;
  // Rolling the camera about its own +z: world_from_rolled = world_from_cam * Rz(roll).
  const Eigen::Matrix3d rolled =
      world_from_cam * Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  Rigid3d cam_from_world;
  cam_from_world.rotation = Eigen::Quaterniond(rolled.transpose()).normalized();
  cam_from_world.translation = -(cam_from_world.rotation * eye_in_world);
  return cam_from_world;
}

}  // namespace svbrdf::common
