#include "common/camera/camera.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numbers>
#include <string>
#include <vector>

namespace svbrdf::common {
namespace {

Camera MakeCamera(CameraModel model) {
  Camera camera;
  camera.camera_id = 1;
  camera.model = model;
  camera.width = 640;
  camera.height = 480;
  switch (model) {
    case CameraModel::kPinhole:
      camera.params = {520.0, 530.0, 321.5, 238.25};
      break;
    case CameraModel::kSimpleRadial:
      camera.params = {520.0, 321.5, 238.25, -0.08};
      break;
    case CameraModel::kOpenCV:
      // Realistic phone-lens values: barrel distortion plus a little decentring.
      camera.params = {520.0, 530.0, 321.5, 238.25, -0.12, 0.03, 0.0015, -0.001};
      break;
  }
  return camera;
}

class CameraModelTest : public testing::TestWithParam<CameraModel> {};

// Every pixel position (a 33 x 25 grid reaching the image border and corners): the ray through it
// projects back to it. 1e-6 px is far below any use (features are ~0.1 px accurate) and far
// above the 1e-10 normalised-coordinate convergence of the undistortion (~5e-8 px here).
TEST_P(CameraModelTest, UnprojectThenProjectReturnsThePixel) {
  const Camera camera = MakeCamera(GetParam());
  ASSERT_TRUE(camera.Validate().ok());
  for (int j = 0; j <= 24; ++j) {
    for (int i = 0; i <= 32; ++i) {
      const Eigen::Vector2d pixel(camera.width * i / 32.0, camera.height * j / 24.0);
      const Eigen::Vector3d ray = camera.CamRayFromImage(pixel);
      EXPECT_NEAR(ray.norm(), 1.0, 1e-12);
      EXPECT_GT(ray.z(), 0.0);
      const Eigen::Vector2d back = camera.ImageFromCam(3.7 * ray);
      EXPECT_NEAR((back - pixel).norm(), 0.0, 1e-6) << "pixel " << pixel.transpose();
    }
  }
}

// Points in front of the camera: the ray through their projection points at them.
TEST_P(CameraModelTest, ProjectThenUnprojectGivesTheDirection) {
  const Camera camera = MakeCamera(GetParam());
  for (double x = -0.6; x <= 0.6; x += 0.1) {
    for (double y = -0.45; y <= 0.45; y += 0.09) {
      const Eigen::Vector3d point_in_cam(2.0 * x, 2.0 * y, 2.0);
      const Eigen::Vector3d ray = camera.CamRayFromImage(camera.ImageFromCam(point_in_cam));
      EXPECT_NEAR((ray - point_in_cam.normalized()).norm(), 0.0, 1e-10);
    }
  }
}

TEST_P(CameraModelTest, OpticalAxisHitsThePrincipalPoint) {
  const Camera camera = MakeCamera(GetParam());
  const Eigen::Vector2d principal_point(321.5, 238.25);
  EXPECT_NEAR((camera.ImageFromCam(Eigen::Vector3d(0, 0, 5)) - principal_point).norm(), 0, 1e-12);
  EXPECT_NEAR((camera.CamRayFromImage(principal_point) - Eigen::Vector3d::UnitZ()).norm(), 0,
              1e-12);
}

// Halving the image keeps the field of view: every point projects to half its pixel coordinates
// (pixel (0,0) is the image corner, so the scale is exact up to rounding, 1e-9 px), and the
// optical axis still hits the principal point, now at half its coordinates.
TEST_P(CameraModelTest, ResizedCameraScalesFocalAndPrincipalPointWithTheSize) {
  const Camera camera = MakeCamera(GetParam());
  const Camera half = ResizedCamera(camera, 320, 240);
  EXPECT_EQ(half.width, 320);
  EXPECT_EQ(half.height, 240);
  EXPECT_EQ(half.model, camera.model);
  EXPECT_EQ(half.camera_id, camera.camera_id);
  EXPECT_NEAR(half.FocalLength(), 0.5 * camera.FocalLength(), 1e-12);
  EXPECT_NEAR(
      (half.ImageFromCam(Eigen::Vector3d(0, 0, 5)) - Eigen::Vector2d(0.5 * 321.5, 0.5 * 238.25))
          .norm(),
      0, 1e-12);
  for (const Eigen::Vector3d& point_in_cam :
       {Eigen::Vector3d(0.3, -0.2, 1.0), Eigen::Vector3d(-0.5, 0.4, 2.0)}) {
    EXPECT_NEAR((half.ImageFromCam(point_in_cam) - 0.5 * camera.ImageFromCam(point_in_cam)).norm(),
                0, 1e-9);
  }
  // Distortion acts on normalised coordinates: its coefficients are unchanged.
  const int n = NumCameraParams(camera.model);
  const int first_distortion = camera.model == CameraModel::kSimpleRadial ? 3 : 4;
  for (int i = first_distortion; i < n; ++i) EXPECT_EQ(half.params[i], camera.params[i]);
}

TEST_P(CameraModelTest, ResizedCameraToTheSameSizeIsTheSameCamera) {
  const Camera camera = MakeCamera(GetParam());
  const Camera same = ResizedCamera(camera, camera.width, camera.height);
  EXPECT_EQ(same.width, camera.width);
  EXPECT_EQ(same.height, camera.height);
  EXPECT_EQ(same.params, camera.params);  // exactly: every factor is 1
}

INSTANTIATE_TEST_SUITE_P(AllModels, CameraModelTest,
                         testing::Values(CameraModel::kPinhole, CameraModel::kSimpleRadial,
                                         CameraModel::kOpenCV),
                         [](const testing::TestParamInfo<CameraModel>& info) {
                           std::string name = CameraModelName(info.param);
                           name.erase(std::remove(name.begin(), name.end(), '_'), name.end());
                           return name;
                         });

// Values worked out by hand from COLMAP's formulas (SimpleRadialCameraModel, OpenCVCameraModel).
TEST(CameraTest, SimpleRadialMatchesColmapFormula) {
  Camera camera{.camera_id = 1,
                .model = CameraModel::kSimpleRadial,
                .width = 100,
                .height = 80,
                .params = {100.0, 50.0, 40.0, 0.1}};
  // u = 0.25, v = 0.5, r^2 = 0.3125, u' = u (1 + k r^2) = 0.2578125, v' = 0.515625.
  const Eigen::Vector2d pixel = camera.ImageFromCam(Eigen::Vector3d(1, 2, 4));
  EXPECT_DOUBLE_EQ(pixel.x(), 75.78125);
  EXPECT_DOUBLE_EQ(pixel.y(), 91.5625);
}

TEST(CameraTest, OpenCVMatchesColmapFormula) {
  Camera camera{.camera_id = 1,
                .model = CameraModel::kOpenCV,
                .width = 100,
                .height = 80,
                .params = {100.0, 110.0, 50.0, 40.0, 0.1, 0.01, 0.001, 0.002}};
  // u = 0.25, v = 0.5: radial = k1 r2 + k2 r2^2 = 0.0322265625,
  // du = u radial + 2 p1 u v + p2 (r2 + 2 u^2) = 0.009181640625,
  // dv = v radial + 2 p2 u v + p1 (r2 + 2 v^2) = 0.01742578125.
  const Eigen::Vector2d pixel = camera.ImageFromCam(Eigen::Vector3d(1, 2, 4));
  EXPECT_NEAR(pixel.x(), 100.0 * 0.259181640625 + 50.0, 1e-12);
  EXPECT_NEAR(pixel.y(), 110.0 * 0.51742578125 + 40.0, 1e-12);
}

TEST(CameraTest, PinholeFactoryCentresThePrincipalPointInColmapPixelConvention) {
  const Camera camera = Camera::Pinhole(7, 4, 2, 10.0);
  EXPECT_TRUE(camera.Validate().ok());
  EXPECT_EQ(camera.camera_id, 7);
  // Pixel centres are at 0.5, 1.5, 2.5, 3.5: the image centre is x = 2, y = 1.
  EXPECT_EQ(camera.params, (std::vector<double>{10.0, 10.0, 2.0, 1.0}));
  // The centre of the top-left pixel, (0.5, 0.5), is 1.5 px left of and 0.5 px above the axis.
  const Eigen::Vector3d ray = camera.CamRayFromImage(Eigen::Vector2d(0.5, 0.5));
  EXPECT_NEAR(ray.x() / ray.z(), -0.15, 1e-15);
  EXPECT_NEAR(ray.y() / ray.z(), -0.05, 1e-15);
  EXPECT_DOUBLE_EQ(camera.FocalLength(), 10.0);
}

// A non-uniform resize scales x quantities by width ratio and y quantities by height ratio;
// SIMPLE_RADIAL's single focal length takes the mean of the two.
TEST(CameraTest, ResizedCameraScalesEachAxisByItsOwnRatio) {
  const Camera pinhole = ResizedCamera(MakeCamera(CameraModel::kPinhole), 160, 360);  // 1/4, 3/4
  EXPECT_EQ(pinhole.params, (std::vector<double>{130.0, 397.5, 80.375, 178.6875}));
  const Camera radial = ResizedCamera(MakeCamera(CameraModel::kSimpleRadial), 160, 360);
  EXPECT_EQ(radial.params, (std::vector<double>{260.0, 80.375, 178.6875, -0.08}));
}

TEST(CameraTest, DownscaledCameraDividesBothSizesRoundingDown) {
  Camera camera = MakeCamera(CameraModel::kOpenCV);
  camera.height = 479;
  const Camera half = DownscaledCamera(camera, 2);
  EXPECT_EQ(half.width, 320);
  EXPECT_EQ(half.height, 239);
  EXPECT_EQ(half.params, ResizedCamera(camera, 320, 239).params);
  EXPECT_EQ(DownscaledCamera(camera, 1000).width, 1);  // never below 1 x 1
  EXPECT_EQ(DownscaledCamera(camera, 1000).height, 1);
  for (int factor : {1, 0, -3}) {
    const Camera same = DownscaledCamera(camera, factor);
    EXPECT_EQ(same.width, camera.width);
    EXPECT_EQ(same.height, camera.height);
    EXPECT_EQ(same.params, camera.params);
  }
}

TEST(CameraTest, DownscaledToWidthKeepsTheAspectRoundingTheHeight) {
  Camera camera = MakeCamera(CameraModel::kSimpleRadial);
  camera.height = 479;
  const Camera narrow = DownscaledToWidth(camera, 320);
  EXPECT_EQ(narrow.width, 320);
  EXPECT_EQ(narrow.height, 240);  // 239.5 rounds up (DownscaledCamera's factor 2 gives 239)
  EXPECT_EQ(narrow.params, ResizedCamera(camera, 320, 240).params);
  EXPECT_EQ(DownscaledToWidth(camera, 100).height, 75);  // 74.84
  EXPECT_EQ(DownscaledToWidth(camera, 1).height, 1);
  for (int max_width : {640, 641, 4000}) {
    const Camera same = DownscaledToWidth(camera, max_width);
    EXPECT_EQ(same.width, 640);
    EXPECT_EQ(same.height, 479);
    EXPECT_EQ(same.params, camera.params);
  }
}

TEST(CameraTest, FocalLengthIsTheMean) {
  EXPECT_DOUBLE_EQ(MakeCamera(CameraModel::kPinhole).FocalLength(), 525.0);
  EXPECT_DOUBLE_EQ(MakeCamera(CameraModel::kSimpleRadial).FocalLength(), 520.0);
  EXPECT_DOUBLE_EQ(MakeCamera(CameraModel::kOpenCV).FocalLength(), 525.0);
}

TEST(CameraTest, ModelNamesRoundTrip) {
  for (CameraModel model :
       {CameraModel::kPinhole, CameraModel::kSimpleRadial, CameraModel::kOpenCV}) {
    auto parsed = CameraModelFromName(CameraModelName(model));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, model);
  }
  EXPECT_EQ(NumCameraParams(CameraModel::kPinhole), 4);
  EXPECT_EQ(NumCameraParams(CameraModel::kSimpleRadial), 4);
  EXPECT_EQ(NumCameraParams(CameraModel::kOpenCV), 8);
  auto bad = CameraModelFromName("FISHEYE");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("FISHEYE"), std::string::npos);
  EXPECT_NE(bad.status().message().find("SIMPLE_RADIAL"), std::string::npos);
}

TEST(CameraTest, ValidateNamesTheBadField) {
  struct Case {
    std::string field;
    Camera camera;
  };
  Camera good = MakeCamera(CameraModel::kOpenCV);
  std::vector<Case> cases;
  cases.push_back({"width", good});
  cases.back().camera.width = 0;
  cases.push_back({"height", good});
  cases.back().camera.height = -3;
  cases.push_back({"params must hold 8", good});
  cases.back().camera.params.pop_back();
  cases.push_back({"params[5]", good});
  cases.back().camera.params[5] = std::nan("");
  cases.push_back({"focal length", good});
  cases.back().camera.params[1] = -1.0;
  cases.push_back({"camera_id", good});
  cases.back().camera.camera_id = -1;
  for (const Case& c : cases) {
    const absl::Status status = c.camera.Validate();
    ASSERT_FALSE(status.ok()) << c.field;
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(status.message().find(c.field), std::string::npos) << status.message();
  }
}

Rigid3d RandomRigid(int seed) {
  std::srand(seed);
  Rigid3d t;
  t.rotation = Eigen::Quaterniond(Eigen::Vector4d::Random()).normalized();
  t.translation = Eigen::Vector3d::Random() * 3.0;
  return t;
}

TEST(Rigid3dTest, InverseUndoesTheTransform) {
  for (int seed = 1; seed <= 20; ++seed) {
    const Rigid3d b_from_a = RandomRigid(seed);
    const Eigen::Vector3d x_a = Eigen::Vector3d::Random();
    EXPECT_NEAR((b_from_a.Inverse() * (b_from_a * x_a) - x_a).norm(), 0.0, 1e-12);
    const Rigid3d identity = b_from_a * b_from_a.Inverse();
    EXPECT_NEAR(identity.translation.norm(), 0.0, 1e-12);
    EXPECT_NEAR(identity.rotation.angularDistance(Eigen::Quaterniond::Identity()), 0.0, 1e-7);
  }
}

TEST(Rigid3dTest, CompositionAppliesRightThenLeft) {
  for (int seed = 1; seed <= 20; ++seed) {
    const Rigid3d b_from_a = RandomRigid(seed);
    const Rigid3d c_from_b = RandomRigid(seed + 100);
    const Rigid3d d_from_c = RandomRigid(seed + 200);
    const Eigen::Vector3d x_a = Eigen::Vector3d::Random();
    EXPECT_NEAR(((c_from_b * b_from_a) * x_a - c_from_b * (b_from_a * x_a)).norm(), 0.0, 1e-12);
    // (c_from_b b_from_a)^-1 = a_from_b b_from_c, and composition is associative.
    const Rigid3d inverse_of_product = (c_from_b * b_from_a).Inverse();
    const Rigid3d product_of_inverses = b_from_a.Inverse() * c_from_b.Inverse();
    EXPECT_NEAR((inverse_of_product.ToMatrix() - product_of_inverses.ToMatrix()).norm(), 0, 1e-12);
    EXPECT_NEAR((((d_from_c * c_from_b) * b_from_a).ToMatrix() -
                 (d_from_c * (c_from_b * b_from_a)).ToMatrix())
                    .norm(),
                0.0, 1e-12);
  }
}

TEST(Rigid3dTest, ToMatrixMatchesTheTransform) {
  const Rigid3d b_from_a = RandomRigid(5);
  const Eigen::Vector3d x_a(0.3, -1.2, 2.5);
  EXPECT_NEAR((b_from_a.ToMatrix() * x_a.homogeneous() - b_from_a * x_a).norm(), 0.0, 1e-12);
}

TEST(ImageTest, CentreAndViewDirection) {
  Image image;
  image.cam_from_world =
      LookAt(Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(1, 2, -7), Eigen::Vector3d::UnitY());
  EXPECT_NEAR((image.CenterInWorld() - Eigen::Vector3d(1, 2, 3)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((image.ViewDirectionInWorld() - Eigen::Vector3d(0, 0, -1)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((image.cam_from_world * image.CenterInWorld()).norm(), 0.0, 1e-12);
}

TEST(LookAtTest, TargetOnAxisAndUpIsImageMinusY) {
  const Camera camera = Camera::Pinhole(1, 640, 480, 500.0);
  const Eigen::Vector3d eye(0.4, -2.0, 0.7);
  const Eigen::Vector3d target(0.1, 0.2, 0.3);
  const Eigen::Vector3d up(0.1, 0.2, 1.0);  // not perpendicular to the view: LookAt fixes that
  const Rigid3d cam_from_world = LookAt(eye, target, up);
  EXPECT_NEAR(cam_from_world.rotation.norm(), 1.0, 1e-12);

  const Eigen::Vector3d target_in_cam = cam_from_world * target;
  EXPECT_NEAR(target_in_cam.z(), (target - eye).norm(), 1e-12);
  EXPECT_NEAR((camera.ImageFromCam(target_in_cam) - Eigen::Vector2d(320, 240)).norm(), 0, 1e-9);

  // A point above the target (world up) lands straight above the principal point in the image.
  const Eigen::Vector2d above = camera.ImageFromCam(cam_from_world * (target + 0.05 * up));
  EXPECT_NEAR(above.x(), 320.0, 1e-9);
  EXPECT_LT(above.y(), 240.0 - 1.0);
  // Camera +x (image right) is view direction x up: right-handed with +y down.
  const Eigen::Vector3d right_in_world =
      cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(right_in_world.dot(up), 0.0, 1e-12);
  EXPECT_NEAR((right_in_world - (target - eye).cross(up).normalized()).norm(), 0.0, 1e-12);
}

TEST(LookAtTest, RollTurnsTheCameraAboutItsAxis) {
  const Camera camera = Camera::Pinhole(1, 640, 480, 500.0);
  const Eigen::Vector3d eye(0, -3, 0);
  const Eigen::Vector3d target(0, 0, 0);
  const Eigen::Vector3d up(0, 0, 1);
  const Rigid3d rolled = LookAt(eye, target, up, std::numbers::pi / 2);
  EXPECT_NEAR((camera.ImageFromCam(rolled * target) - Eigen::Vector2d(320, 240)).norm(), 0, 1e-9);
  // Rolled by +90 degrees about +z, the camera's +x is the unrolled +y (image down), so world up
  // (the unrolled -y) now points to image -x: left of the principal point.
  const Eigen::Vector2d above = camera.ImageFromCam(rolled * Eigen::Vector3d(0, 0, 0.1));
  EXPECT_NEAR(above.y(), 240.0, 1e-9);
  EXPECT_LT(above.x(), 320.0 - 1.0);
  // No roll: a full turn gives the unrolled pose back.
  const Rigid3d full_turn = LookAt(eye, target, up, 2 * std::numbers::pi);
  EXPECT_NEAR((full_turn.ToMatrix() - LookAt(eye, target, up).ToMatrix()).norm(), 0.0, 1e-12);
}

TEST(LookAtTest, UpParallelToViewStillGivesARotation) {
  const Rigid3d cam_from_world =
      LookAt(Eigen::Vector3d(0, 0, 5), Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, 2));
  const Eigen::Matrix3d r = cam_from_world.rotation.toRotationMatrix();
  EXPECT_NEAR((r * r.transpose() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
  EXPECT_NEAR((cam_from_world * Eigen::Vector3d::Zero() - Eigen::Vector3d(0, 0, 5)).norm(), 0.0,
              1e-12);
}

}  // namespace
}  // namespace svbrdf::common
