#include "common/formats/colmap_model.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace svbrdf::common {
namespace {

namespace fs = std::filesystem;

class ColmapModelTest : public testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(testing::TempDir()) /
           ("colmap_model_test_" + std::to_string(::getpid()) + "_" +
            testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  static void WriteText(const std::string& path, const std::string& content) {
    std::ofstream(path, std::ios::trunc) << content;
  }
  static std::string ReadText(const std::string& path) {
    std::ifstream in(path);
    std::stringstream buffer;
    buffer << in.rdbuf();
    return buffer.str();
  }

  fs::path dir_;
};

// Three cameras (one per model), three images (the last without 2D points), four points.
// Values are chosen to need all 17 digits (1/3, 0.1) and to include signs and exponents.
SparseModel MakeModel() {
  SparseModel model;
  model.cameras[1] = Camera::Pinhole(1, 640, 480, 1.0 / 3.0 * 1500.0);
  model.cameras[2] = Camera{.camera_id = 2,
                            .model = CameraModel::kSimpleRadial,
                            .width = 4032,
                            .height = 3024,
                            .params = {2995.7142857142858, 2016.0, 1512.0, -0.1}};
  model.cameras[7] =
      Camera{.camera_id = 7,
             .model = CameraModel::kOpenCV,
             .width = 1920,
             .height = 1080,
             .params = {1400.25, 1401.5, 959.5, 540.125, -0.12, 0.034, 1.5e-4, -2.25e-5}};
  for (int i = 1; i <= 3; ++i) {
    Image image;
    image.image_id = i * 10;
    image.camera_id = i == 1 ? 1 : i == 2 ? 2 : 7;
    image.name = "IMG_000" + std::to_string(i) + ".jpg";
    image.cam_from_world = LookAt(Eigen::Vector3d(std::cos(i), std::sin(i), 0.1 * i) * 2.5,
                                  Eigen::Vector3d(0.01, -0.02, 0.0), Eigen::Vector3d::UnitZ());
    model.images[image.image_id] = image;
  }
  model.points2d[10] = {{100.5, 200.25}, {1.0 / 3.0, 479.999}, {320.0, 240.0}};
  model.points2d[20] = {{1234.5678, 2345.6789}, {0.5, 0.5}};
  model.points3d.push_back({.point3d_id = 5,
                            .xyz = {0.1, -0.2, 0.3},
                            .rgb = {255, 0, 128},
                            .error = 0.75,
                            .track = {{10, 0}, {20, 1}}});
  model.points3d.push_back({.point3d_id = 1000000000007,
                            .xyz = {-1e-17, 2.5e3, 1.0 / 3.0},
                            .rgb = {1, 2, 3},
                            .error = 1.0 / 7.0,
                            .track = {{10, 2}}});
  model.points3d.push_back({.point3d_id = 9,
                            .xyz = {1, 2, 3},
                            .rgb = {9, 9, 9},
                            .error = 0.0,
                            .track = {{10, 1}, {20, 0}, {30, 5}}});  // image 30: no 2D points
  model.points3d.push_back(
      {.point3d_id = 11, .xyz = {4, 5, 6}, .rgb = {0, 0, 0}, .error = 2.0, .track = {}});
  return model;
}

// Exact equality of everything the files store (tolerance 0 unless given).
void ExpectModelsEqual(const SparseModel& a, const SparseModel& b, double tolerance = 0.0) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (const auto& [id, camera] : a.cameras) {
    ASSERT_TRUE(b.cameras.contains(id)) << "camera " << id;
    const Camera& other = b.cameras.at(id);
    EXPECT_EQ(camera.camera_id, other.camera_id);
    EXPECT_EQ(camera.model, other.model);
    EXPECT_EQ(camera.width, other.width);
    EXPECT_EQ(camera.height, other.height);
    EXPECT_EQ(camera.params, other.params) << "camera " << id;
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (const auto& [id, image] : a.images) {
    ASSERT_TRUE(b.images.contains(id)) << "image " << id;
    const Image& other = b.images.at(id);
    EXPECT_EQ(image.image_id, other.image_id);
    EXPECT_EQ(image.camera_id, other.camera_id);
    EXPECT_EQ(image.name, other.name);
    EXPECT_NEAR((image.cam_from_world.rotation.coeffs() - other.cam_from_world.rotation.coeffs())
                    .cwiseAbs()
                    .maxCoeff(),
                0.0, tolerance)
        << "image " << id;
    EXPECT_EQ(image.cam_from_world.translation, other.cam_from_world.translation);
  }
  EXPECT_EQ(a.points2d, b.points2d);
  ASSERT_EQ(a.points3d.size(), b.points3d.size());
  for (size_t i = 0; i < a.points3d.size(); ++i) {
    EXPECT_EQ(a.points3d[i].point3d_id, b.points3d[i].point3d_id);
    EXPECT_EQ(a.points3d[i].xyz, b.points3d[i].xyz);
    EXPECT_EQ(a.points3d[i].rgb, b.points3d[i].rgb);
    EXPECT_EQ(a.points3d[i].error, b.points3d[i].error);
    EXPECT_EQ(a.points3d[i].track, b.points3d[i].track);
  }
}

TEST_F(ColmapModelTest, TextRoundTripKeepsEveryField) {
  const SparseModel model = MakeModel();
  ASSERT_TRUE(model.Validate().ok()) << model.Validate();
  const std::string dir = Path("sparse/0");  // created by the writer
  ASSERT_TRUE(WriteColmapText(dir, model).ok());
  absl::StatusOr<SparseModel> read = ReadColmapText(dir);
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectModelsEqual(model, *read);
  absl::StatusOr<SparseModel> chosen = ReadColmapModel(dir);
  ASSERT_TRUE(chosen.ok()) << chosen.status();
  ExpectModelsEqual(model, *chosen);
}

TEST_F(ColmapModelTest, TextFilesHaveColmapLayout) {
  ASSERT_TRUE(WriteColmapText(dir_.string(), MakeModel()).ok());
  const std::string cameras = ReadText(Path("cameras.txt"));
  EXPECT_EQ(cameras.rfind("# Camera list with one line of data per camera:\n", 0), 0u);
  EXPECT_NE(cameras.find("# Number of cameras: 3\n"), std::string::npos);
  EXPECT_NE(cameras.find("\n2 SIMPLE_RADIAL 4032 3024 2995.714285714286 2016 1512 -0.1\n"),
            std::string::npos)
      << cameras;
  const std::string images = ReadText(Path("images.txt"));
  EXPECT_NE(images.find("# Image list with two lines of data per image:\n"), std::string::npos);
  EXPECT_NE(images.find("# Number of images: 3, mean observations per image: 2\n"),
            std::string::npos)
      << images;
  // Image 10's POINTS2D line: X Y POINT3D_ID with the owning points from the tracks.
  EXPECT_NE(images.find("\n100.5 200.25 5 0.3333333333333333 479.999 9 320 240 1000000000007\n"),
            std::string::npos)
      << images;
  // Image 30 has no 2D points: its second line is empty, and the file ends there.
  EXPECT_TRUE(images.ends_with(" 7 IMG_0003.jpg\n\n")) << images;
  const std::string points = ReadText(Path("points3D.txt"));
  EXPECT_NE(points.find("# Number of points: 4, mean track length: 1.5\n"), std::string::npos);
  EXPECT_NE(points.find("\n5 0.1 -0.2 0.3 255 0 128 0.75 10 0 20 1\n"), std::string::npos);
}

TEST_F(ColmapModelTest, FindImageByName) {
  const SparseModel model = MakeModel();
  const Image* image = model.FindImageByName("IMG_0002.jpg");
  ASSERT_NE(image, nullptr);
  EXPECT_EQ(image->image_id, 20);
  EXPECT_EQ(model.FindImageByName("IMG_0002"), nullptr);
}

TEST_F(ColmapModelTest, SimplePinholeAndRadialReadAsEquivalentModels) {
  WriteText(Path("cameras.txt"),
            "# comment\n1 SIMPLE_PINHOLE 100 80 90 50 40\n\n2 RADIAL 100 80 90 50 40 0.1 0.01\n");
  WriteText(Path("images.txt"), "");
  absl::StatusOr<SparseModel> model = ReadColmapText(dir_.string());  // no points3D.txt: fine
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_EQ(model->cameras.at(1).model, CameraModel::kPinhole);
  EXPECT_EQ(model->cameras.at(1).params, (std::vector<double>{90, 90, 50, 40}));
  EXPECT_EQ(model->cameras.at(2).model, CameraModel::kOpenCV);
  EXPECT_EQ(model->cameras.at(2).params, (std::vector<double>{90, 90, 50, 40, 0.1, 0.01, 0, 0}));
  EXPECT_TRUE(model->points3d.empty());
}

TEST_F(ColmapModelTest, QuaternionsAreNormalisedAndCrlfIsAccepted) {
  WriteText(Path("cameras.txt"), "1 PINHOLE 100 80 90 90 50 40\r\n");
  WriteText(Path("images.txt"), "3 2 0 0 0 1 2 3 1 a.png\r\n\r\n");
  absl::StatusOr<SparseModel> model = ReadColmapText(dir_.string());
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_DOUBLE_EQ(model->images.at(3).cam_from_world.rotation.w(), 1.0);
  EXPECT_EQ(model->images.at(3).name, "a.png");
}

struct ParseErrorCase {
  std::string file;     // which file to replace
  std::string content;  // its new content
  std::string where;    // expected "file:line"
  std::string what;     // expected part of the message
};

TEST_F(ColmapModelTest, ParseErrorsNameFileAndLine) {
  const std::string cameras = "# header\n1 PINHOLE 640 480 500 500 320 240\n";
  const std::string images = "# header\n# header\n4 1 0 0 0 0 0 0 1 a.jpg\n10 20 -1 30 40 -1\n";
  const std::vector<ParseErrorCase> cases = {
      {"cameras.txt", "# c\n\n1 PINHOLE 640 480 500 500 320\n",
       "cameras.txt:3:", "takes 4 parameters"},
      {"cameras.txt", "1 OPENCV_FISHEYE 640 480 1 1 1 1 0 0 0 0\n",
       "cameras.txt:1:", "--ImageReader.camera_model"},
      {"cameras.txt", "1 FANCY 640 480 1 1 1 1\n", "cameras.txt:1:", "unknown camera model"},
      {"cameras.txt", "1 PINHOLE 640 x 500 500 320 240\n", "cameras.txt:1:", "WIDTH"},
      {"cameras.txt", "1 PINHOLE 640 480 -5 500 320 240\n", "cameras.txt:1:", "focal length"},
      {"cameras.txt", cameras + "1 PINHOLE 640 480 5 5 3 2\n", "cameras.txt:3:", "twice"},
      {"images.txt", "# h\n4 1 0 0 0 0 0 0 9 a.jpg\n\n", "images.txt:2:", "camera 9"},
      {"images.txt", "4 1 0 0 0 0 0 zero 1 a.jpg\n\n", "images.txt:1:", "\"zero\""},
      {"images.txt", "4 0 0 0 0 0 0 0 1 a.jpg\n\n", "images.txt:1:", "not a rotation"},
      {"images.txt", "4 1 0 0 0 0 0 0 1\n", "images.txt:1:", "NAME"},
      {"images.txt", "4 1 0 0 0 0 0 0 1 a.jpg\n1 2 3 4\n", "images.txt:2:", "multiple of 3"},
      {"points3D.txt", "# p\n7 1 2 3 255 255 256 0.5\n", "points3D.txt:2:", "0-255"},
      {"points3D.txt", "7 1 2 3 1 1 1 0.5 4 0 5 0\n", "points3D.txt:1:", "image 5"},
      {"points3D.txt", "7 1 2 3 1 1 1 0.5 4 2\n", "points3D.txt:1:", "has 2 2D points"},
      {"points3D.txt", "7 1 2 3 1 1 1 0.5 4\n", "points3D.txt:1:", "pairs"},
      {"points3D.txt", "7 1 2 3 1 1 1 0.5\n\n7 1 2 3 1 1 1 0.5\n", "points3D.txt:3:", "twice"},
  };
  for (const ParseErrorCase& c : cases) {
    WriteText(Path("cameras.txt"), cameras);
    WriteText(Path("images.txt"), images);
    WriteText(Path("points3D.txt"), "");
    WriteText(Path(c.file), c.content);
    const absl::Status status = ReadColmapText(dir_.string()).status();
    ASSERT_FALSE(status.ok()) << c.file << ": " << c.content;
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(status.message().find(Path(c.where)), std::string::npos) << status;
    EXPECT_NE(status.message().find(c.what), std::string::npos) << status;
  }
}

// Found by tests/fuzz/fuzz_colmap: a name with a space parsed as the rest of its line and came
// back in a model that Validate() (and COLMAP) refuse.
TEST_F(ColmapModelTest, ReadRefusesWhatValidateRefuses) {
  WriteText(Path("cameras.txt"), "1 PINHOLE 640 480 500 500 320 240\n");
  WriteText(Path("images.txt"), "4 1 0 0 0 0 0 0 1 IMG_00Y, QZ, TX01.jpg\n\n");
  WriteText(Path("points3D.txt"), "");
  const absl::Status status = ReadColmapText(dir_.string()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("without spaces"), std::string::npos) << status;
  EXPECT_NE(status.message().find(dir_.string()), std::string::npos) << status;
}

TEST_F(ColmapModelTest, MissingFilesAreNotFound) {
  EXPECT_EQ(ReadColmapText(Path("nothing")).status().code(), absl::StatusCode::kNotFound);
  const absl::Status status = ReadColmapModel(dir_.string()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  EXPECT_NE(status.message().find("cameras.txt"), std::string::npos) << status;
  WriteText(Path("cameras.txt"), "");
  EXPECT_NE(ReadColmapModel(dir_.string()).status().message().find("images.txt"),
            std::string::npos);
}

TEST_F(ColmapModelTest, WriteRefusesModelsColmapCannotRead) {
  SparseModel model = MakeModel();
  model.images.at(20).name = "my photo.jpg";
  absl::Status status = WriteColmapText(dir_.string(), model);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("without spaces"), std::string::npos) << status;

  model = MakeModel();
  model.points3d[1].track.push_back({20, 1});  // already in point 5's track
  status = WriteColmapText(dir_.string(), model);
  EXPECT_NE(status.message().find("in the tracks of points 5 and 1000000000007"), std::string::npos)
      << status;

  model = MakeModel();
  model.images.at(30).camera_id = 3;
  status = WriteColmapText(dir_.string(), model);
  EXPECT_NE(status.message().find("uses camera 3"), std::string::npos) << status;
  EXPECT_TRUE(fs::is_empty(dir_));  // nothing written
}

bool ColmapOnPath() { return std::system("command -v colmap > /dev/null 2>&1") == 0; }

// The real COLMAP 3.8 converts our text model to binary; reading that back gives the model.
TEST_F(ColmapModelTest, ReadsBinaryWrittenByColmap) {
  if (!ColmapOnPath()) GTEST_SKIP() << "colmap is not on PATH";
  const SparseModel model = MakeModel();
  const std::string text_dir = Path("text");
  const std::string binary_dir = Path("binary");
  ASSERT_TRUE(WriteColmapText(text_dir, model).ok());
  fs::create_directories(binary_dir);
  const std::string log = Path("colmap.log");
  const std::string command = "colmap model_converter --input_path '" + text_dir +
                              "' --output_path '" + binary_dir + "' --output_type BIN > '" + log +
                              "' 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << ReadText(log);
  ASSERT_TRUE(fs::exists(fs::path(binary_dir) / "images.bin")) << ReadText(log);

  absl::StatusOr<SparseModel> binary = ReadColmapBinary(binary_dir);
  ASSERT_TRUE(binary.ok()) << binary.status();
  // COLMAP orders points by id; ours keeps file order. Compare in COLMAP's order.
  SparseModel expected = model;
  std::sort(expected.points3d.begin(), expected.points3d.end(),
            [](const Point3D& a, const Point3D& b) { return a.point3d_id < b.point3d_id; });
  std::sort(binary->points3d.begin(), binary->points3d.end(),
            [](const Point3D& a, const Point3D& b) { return a.point3d_id < b.point3d_id; });
  ExpectModelsEqual(expected, *binary);

  // ReadColmapModel prefers the binary files.
  absl::StatusOr<SparseModel> chosen = ReadColmapModel(binary_dir);
  ASSERT_TRUE(chosen.ok()) << chosen.status();
  EXPECT_EQ(chosen->images.size(), 3u);

  // A truncated binary file: the error names the file and the byte offset.
  const fs::path images_bin = fs::path(binary_dir) / "images.bin";
  fs::resize_file(images_bin, fs::file_size(images_bin) - 5);
  const absl::Status status = ReadColmapBinary(binary_dir).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find(images_bin.string() + ": at byte"), std::string::npos) << status;
}

}  // namespace
}  // namespace svbrdf::common
