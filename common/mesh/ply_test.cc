#include "common/mesh/ply.h"

#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace svbrdf::common {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
using ::testing::StartsWith;

// A fresh directory per test, so that tests can run in parallel.
std::string TestDir() {
  const testing::TestInfo* info = testing::UnitTest::GetInstance()->current_test_info();
  std::string name = std::string(info->test_suite_name()) + "_" + info->name();
  for (char& c : name) {
    if (c == '/') c = '_';
  }
  const std::filesystem::path dir =
      std::filesystem::path(testing::TempDir()) / ("svbrdf_ply_" + std::to_string(getpid())) / name;
  std::filesystem::create_directories(dir);
  return dir.string();
}

void WriteFile(const std::string& path, const std::string& bytes) {
  std::ofstream file(path, std::ios::binary);
  file.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(file.good()) << path;
}

std::string ReadFile(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::stringstream buffer;
  buffer << file.rdbuf();
  return buffer.str();
}

// Appends `value` as the raw bytes of T in the requested byte order.
template <typename T>
void Put(T value, std::string* out, bool big_endian = false) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  if (big_endian != (std::endian::native == std::endian::big)) {
    std::reverse(bytes, bytes + sizeof(T));
  }
  out->append(bytes, sizeof(T));
}

// Octahedron with awkward (but float-exact) coordinates, radial normals and two weights.
Mesh MakeTestMesh() {
  Mesh mesh;
  mesh.positions = {{1.5, 0, 0},   {-1.5, 0, 0}, {0, 2.25, 0},
                    {0, -2.25, 0}, {0, 0, 0.1f}, {0, 0, -1e-3f}};
  for (const Eigen::Vector3d& p : mesh.positions) {
    mesh.normals.push_back(p.normalized().cast<float>().cast<double>());
  }
  mesh.triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4},
                    {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  mesh.vertex_properties = {{"w0", {0.f, 0.125f, 1.f / 3.f, 0.7f, 1e-7f, 1.f}},
                            {"w1", {1.f, 0.875f, 2.f / 3.f, 0.3f, 1.f - 1e-7f, 0.f}}};
  return mesh;
}

void ExpectSameMesh(const Mesh& read, const Mesh& written) {
  ASSERT_EQ(read.NumVertices(), written.NumVertices());
  ASSERT_EQ(read.normals.size(), written.normals.size());
  ASSERT_EQ(read.vertex_properties.size(), written.vertex_properties.size());
  for (size_t v = 0; v < written.NumVertices(); ++v) {
    // Stored as float: equal to the float-rounded input, bit for bit.
    EXPECT_EQ(read.positions[v], written.positions[v].cast<float>().cast<double>()) << v;
    if (!written.normals.empty()) {
      EXPECT_EQ(read.normals[v], written.normals[v].cast<float>().cast<double>()) << v;
    }
  }
  for (size_t p = 0; p < written.vertex_properties.size(); ++p) {
    EXPECT_EQ(read.vertex_properties[p].name, written.vertex_properties[p].name);
    EXPECT_EQ(read.vertex_properties[p].values, written.vertex_properties[p].values);
  }
  EXPECT_EQ(read.triangles, written.triangles);
}

class PlyRoundTripTest : public testing::TestWithParam<PlyFormat> {};

TEST_P(PlyRoundTripTest, PreservesEverything) {
  const std::string path = TestDir() + "/mesh.ply";
  const Mesh mesh = MakeTestMesh();
  ASSERT_TRUE(WritePly(path, mesh, GetParam()).ok());
  const absl::StatusOr<Mesh> read = ReadPly(path);
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectSameMesh(*read, mesh);
  // No temporary file is left behind.
  int files = 0;
  for ([[maybe_unused]] const auto& entry :
       std::filesystem::directory_iterator(std::filesystem::path(path).parent_path())) {
    ++files;
  }
  EXPECT_EQ(files, 1);
}

TEST_P(PlyRoundTripTest, WithoutNormalsOrPropertiesOrFaces) {
  const std::string path = TestDir() + "/points.ply";
  Mesh mesh = MakeTestMesh();
  mesh.normals.clear();
  mesh.vertex_properties.clear();
  ASSERT_TRUE(WritePly(path, mesh, GetParam()).ok());
  absl::StatusOr<Mesh> read = ReadPly(path);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_TRUE(read->normals.empty());
  ExpectSameMesh(*read, mesh);

  mesh.triangles.clear();
  ASSERT_TRUE(WritePly(path, mesh, GetParam()).ok());  // overwrites
  read = ReadPly(path);
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectSameMesh(*read, mesh);
}

INSTANTIATE_TEST_SUITE_P(Formats, PlyRoundTripTest,
                         testing::Values(PlyFormat::kBinaryLittleEndian, PlyFormat::kAscii),
                         [](const testing::TestParamInfo<PlyFormat>& info) {
                           return info.param == PlyFormat::kAscii ? "Ascii" : "Binary";
                         });

TEST(PlyTest, WritesStandardHeaderThatColmapAccepts) {
  // COLMAP's reader matches these lines literally (format ... 1.0, property float x, ...).
  const std::string path = TestDir() + "/mesh.ply";
  ASSERT_TRUE(WritePly(path, MakeTestMesh()).ok());
  const std::string bytes = ReadFile(path);
  const std::string header = bytes.substr(0, bytes.find("end_header\n") + 11);
  EXPECT_THAT(header, StartsWith("ply\nformat binary_little_endian 1.0\n"));
  EXPECT_THAT(header, HasSubstr("element vertex 6\nproperty float x\nproperty float y\n"
                                "property float z\nproperty float nx\nproperty float ny\n"
                                "property float nz\nproperty float w0\nproperty float w1\n"
                                "element face 8\nproperty list uchar int vertex_indices\n"
                                "end_header\n"));
  // 6 vertices of 8 floats, 8 faces of 1 + 3*4 bytes.
  EXPECT_EQ(bytes.size(), header.size() + 6 * 8 * 4 + 8 * 13);
}

TEST(PlyTest, ReadsUcharColorsAndSkipsExtraElementsAscii) {
  const std::string path = TestDir() + "/colored.ply";
  WriteFile(path,
            "ply\r\n"
            "format ascii 1.0\r\n"
            "comment made by hand\r\n"
            "element vertex 4\r\n"
            "property float x\r\nproperty float y\r\nproperty float z\r\n"
            "property uchar red\r\nproperty uchar green\r\nproperty uchar blue\r\n"
            "element material 2\r\n"
            "property list uchar float coefficients\r\nproperty int id\r\n"
            "element face 1\r\n"
            "property uchar flags\r\n"
            "property list uchar uint vertex_index\r\n"
            "end_header\r\n"
            "0 0 0 255 0 128\r\n"
            "1 0 0 1 2 3\r\n"
            "1 1 0 4 5 6\r\n"
            "0 1 0.5 7 8 9\r\n"
            "3 0.1 0.2 0.3 7\r\n"
            "0 -1\r\n"
            "1 4 0 1 2 3\r\n");
  const absl::StatusOr<Mesh> mesh = ReadPly(path);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_EQ(mesh->NumVertices(), 4u);
  EXPECT_EQ(mesh->positions[3], Eigen::Vector3d(0, 1, 0.5));
  EXPECT_TRUE(mesh->normals.empty());
  ASSERT_NE(mesh->FindProperty("red"), nullptr);
  EXPECT_EQ(mesh->FindProperty("red")->values, (std::vector<float>{255, 1, 4, 7}));
  EXPECT_EQ(mesh->FindProperty("green")->values, (std::vector<float>{0, 2, 5, 8}));
  EXPECT_EQ(mesh->FindProperty("blue")->values, (std::vector<float>{128, 3, 6, 9}));
  // The quad is fan-triangulated.
  EXPECT_EQ(mesh->triangles,
            (std::vector<Eigen::Vector3i>{Eigen::Vector3i(0, 1, 2), Eigen::Vector3i(0, 2, 3)}));
}

// The same content as the ASCII test above, binary, with the extra element between vertices
// and faces so that a wrong skip would misread the faces.
std::string ColoredBinaryPly(bool big_endian) {
  std::string bytes = std::string("ply\nformat ") +
                      (big_endian ? "binary_big_endian" : "binary_little_endian") +
                      " 1.0\n"
                      "element vertex 3\n"
                      "property float x\nproperty float y\nproperty float z\n"
                      "property uchar red\nproperty uchar green\nproperty uchar blue\n"
                      "element edge 2\n"
                      "property int vertex1\nproperty int vertex2\n"
                      "element material 2\n"
                      "property list uchar float coefficients\nproperty int id\n"
                      "element face 1\n"
                      "property list uchar int vertex_indices\n"
                      "end_header\n";
  const float xyz[3][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0.25f}};
  const uint8_t rgb[3][3] = {{255, 0, 128}, {1, 2, 3}, {4, 5, 6}};
  for (int v = 0; v < 3; ++v) {
    for (float c : xyz[v]) Put(c, &bytes, big_endian);
    for (uint8_t c : rgb[v]) Put(c, &bytes, big_endian);
  }
  for (int32_t e : {0, 1, 1, 2}) Put(e, &bytes, big_endian);
  Put<uint8_t>(3, &bytes);
  for (float c : {0.1f, 0.2f, 0.3f}) Put(c, &bytes, big_endian);
  Put<int32_t>(7, &bytes, big_endian);
  Put<uint8_t>(0, &bytes);
  Put<int32_t>(8, &bytes, big_endian);
  Put<uint8_t>(3, &bytes);
  for (int32_t i : {2, 1, 0}) Put(i, &bytes, big_endian);
  return bytes;
}

TEST(PlyTest, ReadsUcharColorsAndSkipsExtraElementsBinary) {
  for (bool big_endian : {false, true}) {
    SCOPED_TRACE(big_endian ? "big endian" : "little endian");
    const std::string path = TestDir() + "/colored.ply";
    WriteFile(path, ColoredBinaryPly(big_endian));
    const absl::StatusOr<Mesh> mesh = ReadPly(path);
    ASSERT_TRUE(mesh.ok()) << mesh.status();
    ASSERT_EQ(mesh->NumVertices(), 3u);
    EXPECT_EQ(mesh->positions[2], Eigen::Vector3d(0, 1, 0.25));
    EXPECT_EQ(mesh->FindProperty("red")->values, (std::vector<float>{255, 1, 4}));
    EXPECT_EQ(mesh->FindProperty("blue")->values, (std::vector<float>{128, 3, 6}));
    EXPECT_EQ(mesh->triangles, (std::vector<Eigen::Vector3i>{Eigen::Vector3i(2, 1, 0)}));
  }
}

TEST(PlyTest, ReadsEveryScalarType) {
  // One vertex; each property uses another type name (old and new spellings mixed).
  const std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex 1\n"
      "property double x\nproperty float32 y\nproperty int16 z\n"
      "property char a\nproperty uint8 b\nproperty short c\nproperty ushort d\n"
      "property int e\nproperty uint f\nproperty float64 g\nproperty int8 h\n"
      "property uint16 i\nproperty int32 j\nproperty uint32 k\nproperty float l\n"
      "element face 0\nproperty list uint16 uint32 vertex_indices\nend_header\n";
  std::string bytes = header;
  Put<double>(-0.5, &bytes);
  Put<float>(2.5f, &bytes);
  Put<int16_t>(-300, &bytes);
  Put<int8_t>(-7, &bytes);
  Put<uint8_t>(200, &bytes);
  Put<int16_t>(-2, &bytes);
  Put<uint16_t>(60000, &bytes);
  Put<int32_t>(-100000, &bytes);
  Put<uint32_t>(4000000000u, &bytes);
  Put<double>(0.1, &bytes);
  Put<int8_t>(-128, &bytes);
  Put<uint16_t>(65535, &bytes);
  Put<int32_t>(123456, &bytes);
  Put<uint32_t>(7, &bytes);
  Put<float>(0.75f, &bytes);
  const std::string path = TestDir() + "/types.ply";
  WriteFile(path, bytes);
  const absl::StatusOr<Mesh> mesh = ReadPly(path);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_EQ(mesh->positions[0], Eigen::Vector3d(-0.5, 2.5, -300));
  const std::vector<std::pair<std::string, float>> expected = {
      {"a", -7.f}, {"b", 200.f},  {"c", -2.f},    {"d", 60000.f},  {"e", -1e5f}, {"f", 4e9f},
      {"g", 0.1f}, {"h", -128.f}, {"i", 65535.f}, {"j", 123456.f}, {"k", 7.f},   {"l", 0.75f}};
  ASSERT_EQ(mesh->vertex_properties.size(), expected.size());
  for (size_t p = 0; p < expected.size(); ++p) {
    EXPECT_EQ(mesh->vertex_properties[p].name, expected[p].first);
    EXPECT_EQ(mesh->vertex_properties[p].values[0], expected[p].second) << expected[p].first;
  }
}

TEST(PlyTest, TruncatedBinaryNamesFileAndCounts) {
  const std::string path = TestDir() + "/short.ply";
  std::string bytes =
      "ply\nformat binary_little_endian 1.0\nelement vertex 5\n"
      "property float x\nproperty float y\nproperty float z\nend_header\n";
  for (int i = 0; i < 3 * 3 + 1; ++i) Put<float>(1.f, &bytes);  // 3 vertices and a bit
  WriteFile(path, bytes);
  const absl::StatusOr<Mesh> mesh = ReadPly(path);
  EXPECT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(),
              AllOf(HasSubstr(path), HasSubstr("header declares 5 vertices but the file ends "
                                               "after 3")));
}

TEST(PlyTest, HugeCountsInHeaderFailWithoutHugeAllocations) {
  // 2e9 vertices of 12 bytes would be 24 GB; the reader must fail on the missing data instead.
  const std::string path = TestDir() + "/liar.ply";
  std::string bytes =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2000000000\n"
      "property float x\nproperty float y\nproperty float z\n"
      "element face 2000000000\nproperty list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < 6; ++i) Put<float>(0.f, &bytes);
  WriteFile(path, bytes);
  EXPECT_THAT(ReadPly(path).status().message(),
              HasSubstr("header declares 2000000000 vertices but the file ends after 2"));
}

// Found by tests/fuzz/fuzz_ply: an element with a huge count and no properties read nothing per
// entry and looped for minutes.
TEST(PlyTest, AnElementWithoutPropertiesCannotHoldEntries) {
  const std::string path = TestDir() + "/empty_element.ply";
  for (const char* format : {"ascii", "binary_little_endian"}) {
    WriteFile(path, std::string("ply\nformat ") + format +
                        " 1.0\nelement marker 11111111113\nelement vertex 1\nproperty float x\n"
                        "property float y\nproperty float z\nend_header\n0 0 0\n");
    const absl::Status status = ReadPly(path).status();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << format;
    EXPECT_THAT(status.message(), HasSubstr("element 'marker' declares 11111111113 entries"));
  }
}

TEST(PlyTest, TruncatedAsciiNamesFileAndCounts) {
  const std::string path = TestDir() + "/short.ply";
  WriteFile(path,
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
            "property float z\nelement face 4\nproperty list uchar int vertex_indices\n"
            "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 2 1\n");
  const absl::StatusOr<Mesh> mesh = ReadPly(path);
  EXPECT_THAT(
      mesh.status().message(),
      AllOf(HasSubstr(path), HasSubstr("header declares 4 faces but the file ends after 2")));
}

TEST(PlyTest, TruncatedFaceListBinary) {
  const std::string path = TestDir() + "/short.ply";
  std::string bytes =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
      "property float y\nproperty float z\nelement face 1\n"
      "property list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < 9; ++i) Put<float>(0.f, &bytes);
  Put<uint8_t>(3, &bytes);
  Put<int32_t>(0, &bytes);  // two indices missing
  WriteFile(path, bytes);
  EXPECT_THAT(ReadPly(path).status().message(),
              HasSubstr("header declares 1 faces but the file ends after 0"));
}

TEST(PlyTest, FaceIndexOutOfRange) {
  const std::string path = TestDir() + "/bad_index.ply";
  WriteFile(path,
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
            "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
            "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 7\n");
  const absl::StatusOr<Mesh> mesh = ReadPly(path);
  EXPECT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(
      mesh.status().message(),
      AllOf(HasSubstr(path), HasSubstr("face 1 refers to vertex 7"), HasSubstr("has 3 vertices")));
}

TEST(PlyTest, NonFiniteVertexFailsOrIsDroppedOnRequest) {
  // Two triangles sharing an edge, plus one whose third corner is NaN (as colmap's Poisson
  // sometimes writes): ReadPly refuses the file; ReadPlyDroppingNonFinite keeps the good two.
  const std::string path = TestDir() + "/nan_vertex.ply";
  WriteFile(path,
            "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
            "property float z\nproperty float w0\nelement face 3\n"
            "property list uchar int vertex_indices\nend_header\n"
            "0 0 0 0.1\n1 0 0 0.2\nnan 0 0 0.3\n0 1 0 0.4\n1 1 0 0.5\n"
            "3 0 1 3\n3 1 2 3\n3 1 4 3\n");
  const absl::StatusOr<Mesh> strict = ReadPly(path);
  EXPECT_EQ(strict.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(strict.status().message(),
              AllOf(HasSubstr(path), HasSubstr("vertex 2 has a non-finite position")));

  int dropped = -1;
  const absl::StatusOr<Mesh> repaired = ReadPlyDroppingNonFinite(path, &dropped);
  ASSERT_TRUE(repaired.ok()) << repaired.status();
  EXPECT_EQ(dropped, 1);
  ASSERT_EQ(repaired->NumVertices(), 4u);
  ASSERT_EQ(repaired->NumTriangles(), 2u);
  // Properties follow their vertices through the renumbering.
  const VertexProperty* w0 = repaired->FindProperty("w0");
  ASSERT_NE(w0, nullptr);
  for (size_t v = 0; v < repaired->NumVertices(); ++v) {
    const Eigen::Vector3d& p = repaired->positions[v];
    EXPECT_NEAR(w0->values[v], 0.1 + 0.1 * p.x() + 0.3 * p.y(), 1e-6) << "vertex " << v;
  }
  EXPECT_NEAR(SurfaceArea(*repaired), 1.0, 1e-12);
}

TEST(PlyTest, NotAPlyFile) {
  const std::string path = TestDir() + "/mesh.obj";
  WriteFile(path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  const absl::StatusOr<Mesh> mesh = ReadPly(path);
  EXPECT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), AllOf(HasSubstr(path), HasSubstr("not a PLY file")));
  WriteFile(path, "");
  EXPECT_THAT(ReadPly(path).status().message(), HasSubstr("not a PLY file"));
}

TEST(PlyTest, MissingFile) {
  const std::string path = TestDir() + "/does_not_exist.ply";
  const absl::StatusOr<Mesh> mesh = ReadPly(path);
  EXPECT_EQ(mesh.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(mesh.status().message(), HasSubstr(path));
}

TEST(PlyTest, HeaderErrors) {
  const std::string path = TestDir() + "/bad_header.ply";
  const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
  WriteFile(path,
            "ply\nformat binary_middle_endian 1.0\nelement vertex 0\n" + xyz + "end_header\n");
  EXPECT_THAT(ReadPly(path).status().message(),
              AllOf(HasSubstr(path), HasSubstr("unknown format 'binary_middle_endian'")));
  WriteFile(path,
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
            "end_header\n0 0\n");
  EXPECT_THAT(ReadPly(path).status().message(),
              AllOf(HasSubstr(path), HasSubstr("no 'z' property")));
  WriteFile(path, "ply\nformat ascii 1.0\nelement vertex 1\nproperty half x\nend_header\n");
  EXPECT_THAT(ReadPly(path).status().message(), HasSubstr("unknown PLY type 'half'"));
  WriteFile(path, "ply\nformat ascii 1.0\nelement vertex 1\n" + xyz);
  EXPECT_THAT(ReadPly(path).status().message(), HasSubstr("no 'end_header'"));
  WriteFile(path,
            "ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int "
            "vertex_indices\nend_header\n");
  EXPECT_THAT(ReadPly(path).status().message(), HasSubstr("no 'element vertex'"));
  WriteFile(path, "ply\nformat ascii 1.0\nelement vertex 1\n" + xyz + "end_header\n0 zero 0\n");
  EXPECT_THAT(ReadPly(path).status().message(), HasSubstr("'zero' is not a number"));
}

TEST(PlyTest, WriteRejectsInvalidMeshesAndNames) {
  const std::string path = TestDir() + "/out.ply";
  Mesh mesh = MakeTestMesh();
  mesh.triangles[0][0] = 99;
  EXPECT_THAT(WritePly(path, mesh).message(), AllOf(HasSubstr(path), HasSubstr("vertex 99")));
  mesh = MakeTestMesh();
  mesh.vertex_properties[0].name = "nx";
  EXPECT_THAT(WritePly(path, mesh).message(), HasSubstr("reserved"));
  mesh.vertex_properties[0].name = "two words";
  EXPECT_THAT(WritePly(path, mesh).message(), HasSubstr("whitespace"));
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_FALSE(WritePly(TestDir() + "/no/such/dir/out.ply", MakeTestMesh()).ok());
}

}  // namespace
}  // namespace svbrdf::common
