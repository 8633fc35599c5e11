// Tests of the export stage: atlas invariants, texture baking against the per-vertex data,
// tangent-space normal round trip, GGX roughness fit, glTF/OBJ writers and the whole export on
// the simulator's tiny truth (held-out renders against the simulator's own photos).
#include "worker/export/export.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <set>

#include "common/image/image_io.h"
#include "common/shapes/shapes.h"
#include "nlohmann/json.hpp"
#include "tests/synth/synth.h"
#include "worker/export/obj.h"

namespace svbrdf::worker {
namespace {

namespace fs = std::filesystem;
using common::FloatImage;
using common::Mesh;
using common::Rgb;
using Eigen::Vector2d;
using Eigen::Vector3d;

fs::path TestDir(const std::string& name) {
  const fs::path dir = fs::path("test-work") / "export_test" / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

common::NativeModel TinyTruth() {
  auto scene = synth::PresetScene("tiny");
  EXPECT_TRUE(scene.ok()) << scene.status();
  auto truth = synth::BuildTruth(*scene);
  EXPECT_TRUE(truth.ok()) << truth.status();
  return *truth;
}

// A w x h grid of squares in the plane spanned by (ex, ey) through `origin`, two triangles each,
// counter-clockwise about ex x ey; normals = ex x ey.
Mesh Grid(int w, int h, const Vector3d& origin, const Vector3d& ex, const Vector3d& ey) {
  Mesh mesh;
  for (int j = 0; j <= h; ++j) {
    for (int i = 0; i <= w; ++i) {
      mesh.positions.push_back(origin + ex * i + ey * j);
      mesh.normals.push_back(ex.cross(ey).normalized());
    }
  }
  for (int j = 0; j < h; ++j) {
    for (int i = 0; i < w; ++i) {
      const int a = j * (w + 1) + i, b = a + 1, c = a + w + 1, d = c + 1;
      mesh.triangles.emplace_back(a, b, d);
      mesh.triangles.emplace_back(a, d, c);
    }
  }
  return mesh;
}

common::Materials OneBasis(const Rgb& albedo, double alpha) {
  common::Materials m;
  common::BasisBrdf b;
  b.diffuse = albedo;
  b.specular =
      common::TabulateLobe(common::AnalyticLobe::kGgx, alpha, Rgb::Constant(0.04), m.model);
  m.bases.push_back(b);
  return m;
}

// Number of atlas triangles containing point p strictly inside.
int Containing(const AtlasMesh& atlas, const std::vector<int>& candidates, const Vector2d& p) {
  int count = 0;
  for (const int t : candidates) {
    const Vector2d a = atlas.uv[atlas.triangles[t][0]], b = atlas.uv[atlas.triangles[t][1]],
                   c = atlas.uv[atlas.triangles[t][2]];
    const double det = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    const double l1 = ((p - a).x() * (c - a).y() - (p - a).y() * (c - a).x()) / det;
    const double l2 = ((b - a).x() * (p - a).y() - (b - a).y() * (p - a).x()) / det;
    const double eps = 1e-6;
    if (l1 > eps && l2 > eps && 1 - l1 - l2 > eps) ++count;
  }
  return count;
}

// Checks the atlas invariants: the source triangles are kept, UVs in [0, 1], every triangle has
// positive UV area, no point of the atlas is inside two triangles (brute force over a fine
// sampling grid, independent of the atlas's own overlap test), charts are 2 * gutter apart.
void ExpectValidAtlas(const AtlasMesh& atlas, const Mesh& mesh, int gutter_px) {
  ASSERT_EQ(atlas.triangles.size(), mesh.triangles.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(atlas.source_vertex[atlas.triangles[t][k]], mesh.triangles[t][k]) << t;
    }
    EXPECT_GT(UvSignedArea(atlas, static_cast<int>(t)), 0.0) << "triangle " << t;
  }
  for (const Vector2d& uv : atlas.uv) {
    EXPECT_TRUE(uv.x() >= 0 && uv.x() <= 1 && uv.y() >= 0 && uv.y() <= 1) << uv.transpose();
  }
  // Sampling grid: 4 points per texel side; bucket triangles by the samples they may contain.
  const int g = 4 * atlas.size_px;
  std::vector<std::vector<int>> bucket(static_cast<size_t>(atlas.size_px) * atlas.size_px);
  for (size_t t = 0; t < atlas.triangles.size(); ++t) {
    Vector2d lo(1, 1), hi(0, 0);
    for (int k = 0; k < 3; ++k) {
      lo = lo.cwiseMin(atlas.uv[atlas.triangles[t][k]]);
      hi = hi.cwiseMax(atlas.uv[atlas.triangles[t][k]]);
    }
    for (int y = int(lo.y() * atlas.size_px);
         y <= std::min(atlas.size_px - 1, int(hi.y() * atlas.size_px)); ++y) {
      for (int x = int(lo.x() * atlas.size_px);
           x <= std::min(atlas.size_px - 1, int(hi.x() * atlas.size_px)); ++x) {
        bucket[static_cast<size_t>(y) * atlas.size_px + x].push_back(static_cast<int>(t));
      }
    }
  }
  int doubly_covered = 0, covered = 0;
  for (int y = 0; y < g; ++y) {
    for (int x = 0; x < g; ++x) {
      const auto& cand = bucket[static_cast<size_t>(y / 4) * atlas.size_px + x / 4];
      if (cand.size() < 1) continue;
      const int c = Containing(atlas, cand, Vector2d((x + 0.37) / g, (y + 0.61) / g));
      covered += c > 0;
      doubly_covered += c > 1;
    }
  }
  EXPECT_EQ(doubly_covered, 0) << "sample points inside two UV triangles";
  EXPECT_GT(covered, 0);
  // Chart boxes (texels) are at least 2 * gutter apart along x or y.
  std::vector<Eigen::AlignedBox2d> boxes(atlas.num_charts);
  for (size_t t = 0; t < atlas.triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      boxes[atlas.triangle_chart[t]].extend(atlas.uv[atlas.triangles[t][k]] * atlas.size_px);
    }
  }
  for (int a = 0; a < atlas.num_charts; ++a) {
    for (int b = a + 1; b < atlas.num_charts; ++b) {
      const double gap_x = std::max(boxes[b].min().x() - boxes[a].max().x(),
                                    boxes[a].min().x() - boxes[b].max().x());
      const double gap_y = std::max(boxes[b].min().y() - boxes[a].max().y(),
                                    boxes[a].min().y() - boxes[b].max().y());
      EXPECT_GE(std::max(gap_x, gap_y), 2.0 * gutter_px - 1e-9) << "charts " << a << ", " << b;
    }
  }
}

TEST(GgxFit, RecoversAlphaOfTabulatedGgx) {
  const common::LobeModel model;
  for (const double alpha : {0.02, 0.05, 0.1, 0.18, 0.3, 0.5, 0.8}) {
    common::BasisBrdf b;
    b.specular =
        common::TabulateLobe(common::AnalyticLobe::kGgx, alpha, Rgb(0.05, 0.04, 0.03), model);
    const GgxFit fit = FitGgx(b, model);
    EXPECT_NEAR(fit.alpha, alpha, 0.05 * alpha) << "alpha " << alpha;
    EXPECT_LT(fit.rms_rel, 0.01) << "alpha " << alpha;
    EXPECT_FALSE(fit.empty);
  }
}

TEST(GgxFit, BeckmannIsApproximatedAndEmptyTableIsRough) {
  const common::LobeModel model;
  common::BasisBrdf beckmann;
  beckmann.specular =
      common::TabulateLobe(common::AnalyticLobe::kBeckmann, 0.3, Rgb::Constant(0.04), model);
  const GgxFit fit = FitGgx(beckmann, model);
  // Beckmann and GGX of the same alpha have similar peaks: the fit lands near it.
  EXPECT_NEAR(fit.alpha, 0.3, 0.1);
  common::BasisBrdf none;
  none.specular.assign(model.num_bins, Rgb::Zero());
  EXPECT_TRUE(FitGgx(none, model).empty);
  EXPECT_EQ(FitGgx(none, model).alpha, 1.0);
}

TEST(Atlas, TinyTruthHasNoOverlapsAndPositiveAreas) {
  const common::NativeModel truth = TinyTruth();
  AtlasOptions options;
  options.size_px = 512;
  auto atlas = BuildAtlas(options, *truth.mesh);
  ASSERT_TRUE(atlas.ok()) << atlas.status();
  ExpectValidAtlas(*atlas, *truth.mesh, options.gutter_px);
  EXPECT_GE(atlas->num_charts, 6);  // a closed blob needs at least the six axis directions
  EXPECT_GT(atlas->used_fraction, 0.2) << "packing wastes most of the atlas";
  std::cout << "tiny truth: " << truth.mesh->NumTriangles() << " triangles, " << atlas->num_charts
            << " charts, " << atlas->uv.size() << " atlas vertices (from "
            << truth.mesh->NumVertices() << "), used " << atlas->used_fraction << "\n";
}

TEST(Atlas, FoldedRampIsSplitIntoChartsThatDoNotOverlap) {
  // A spiral ramp of 1.5 turns: every face points nearly +z and the faces are connected, so a
  // single +z projection would overlap itself.
  Mesh mesh;
  const int steps = 90;
  for (int i = 0; i <= steps; ++i) {
    const double theta = 3 * std::numbers::pi * i / steps;
    for (const double r : {1.0, 2.0}) {
      mesh.positions.emplace_back(r * std::cos(theta), r * std::sin(theta), 0.05 * theta);
    }
  }
  for (int i = 0; i < steps; ++i) {
    const int a = 2 * i, b = a + 1, c = a + 2, d = a + 3;
    mesh.triangles.emplace_back(a, b, d);
    mesh.triangles.emplace_back(a, d, c);
  }
  for (int t = 0; t < static_cast<int>(mesh.NumTriangles()); ++t) {
    ASSERT_GT(common::FaceNormalScaled(mesh, t).normalized().z(), 0.95);
  }
  AtlasOptions options;
  options.size_px = 256;
  auto atlas = BuildAtlas(options, mesh);
  ASSERT_TRUE(atlas.ok()) << atlas.status();
  EXPECT_GE(atlas->num_charts, 2);
  ExpectValidAtlas(*atlas, mesh, options.gutter_px);
}

TEST(Atlas, ConcaveAndBoxyShapesHaveValidAtlases) {
  // Deep dimples and a waist (self-shadowing, normals turning through every axis) and a boxy
  // superellipsoid (large flat faces meeting at rounded edges).
  for (const Mesh& mesh : {common::MakeConcave(0.1, 6, 0.4, 4),
                           common::MakeSuperellipsoid(Vector3d(0.1, 0.06, 0.04), 0.3, 4)}) {
    AtlasOptions options;
    options.size_px = 512;
    options.gutter_px = 3;
    auto atlas = BuildAtlas(options, mesh);
    ASSERT_TRUE(atlas.ok()) << atlas.status();
    ExpectValidAtlas(*atlas, mesh, options.gutter_px);
  }
}

TEST(Atlas, DegenerateTrianglesGetPositiveUvArea) {
  Mesh mesh = Grid(2, 2, Vector3d::Zero(), Vector3d::UnitX(), Vector3d::UnitY());
  mesh.positions.push_back(Vector3d(0.5, 0.5, 0));
  mesh.positions.push_back(Vector3d(0.5, 0.5, 0));
  mesh.normals.push_back(Vector3d::UnitZ());
  mesh.normals.push_back(Vector3d::UnitZ());
  mesh.triangles.emplace_back(0, 9, 10);  // zero area
  AtlasOptions options;
  options.size_px = 64;
  auto atlas = BuildAtlas(options, mesh);
  ASSERT_TRUE(atlas.ok()) << atlas.status();
  ExpectValidAtlas(*atlas, mesh, options.gutter_px);
}

TEST(Atlas, RejectsBadOptionsAndEmptyMeshes) {
  AtlasOptions options;
  options.size_px = 8;
  EXPECT_NE(options.Check().message().find("atlas.size_px"), std::string::npos);
  options = AtlasOptions();
  options.gutter_px = 0;
  EXPECT_NE(options.Check().message().find("atlas.gutter_px"), std::string::npos);
  EXPECT_EQ(BuildAtlas(AtlasOptions(), Mesh()).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(Bake, BaseColourAtVerticesEqualsTheirBlendedAlbedo) {
  common::NativeModel truth = TinyTruth();
  Mesh& mesh = *truth.mesh;
  const common::Materials& materials = *truth.materials;
  ASSERT_EQ(materials.bases.size(), 2u);
  // Hard regions: basis 0 where x > 0, basis 1 elsewhere, so that most vertices have a
  // neighbourhood of one albedo and the texel holding a vertex must show exactly that albedo.
  common::VertexProperty* w0 = mesh.FindProperty("w0");
  common::VertexProperty* w1 = mesh.FindProperty("w1");
  ASSERT_TRUE(w0 && w1);
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    w0->values[v] = mesh.positions[v].x() > 0 ? 1.f : 0.f;
    w1->values[v] = 1.f - w0->values[v];
  }
  AtlasOptions ao;
  ao.size_px = 512;
  auto atlas = BuildAtlas(ao, mesh);
  ASSERT_TRUE(atlas.ok()) << atlas.status();
  const ExportMesh em = MakeExportMesh(*atlas, mesh);
  common::CancelToken cancel;
  auto baked = BakeTextures(BakeOptions(), *atlas, em, mesh, materials, cancel);
  ASSERT_TRUE(baked.ok()) << baked.status();
  const fs::path dir = TestDir("bake_albedo");
  ASSERT_TRUE(common::WriteImage((dir / "base.png").string(), baked->base_color).ok());
  auto png = common::ReadImage((dir / "base.png").string());
  ASSERT_TRUE(png.ok()) << png.status();

  // Vertices whose every neighbour (through triangles) has the same weights.
  std::vector<bool> mixed(mesh.NumVertices(), false);
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const bool same = w0->values[t[0]] == w0->values[t[1]] && w0->values[t[1]] == w0->values[t[2]];
    if (!same) mixed[t[0]] = mixed[t[1]] = mixed[t[2]] = true;
  }
  int tested = 0, worst = 0;
  for (size_t a = 0; a < atlas->uv.size(); ++a) {
    const int v = atlas->source_vertex[a];
    if (mixed[v]) continue;
    const Rgb albedo =
        w0->values[v] * materials.bases[0].diffuse + w1->values[v] * materials.bases[1].diffuse;
    const int x = std::min(ao.size_px - 1, static_cast<int>(atlas->uv[a].x() * ao.size_px));
    const int y = std::min(ao.size_px - 1, static_cast<int>(atlas->uv[a].y() * ao.size_px));
    for (int c = 0; c < 3; ++c) {
      const int expected = static_cast<int>(std::lround(255 * common::LinearToSrgb(albedo[c])));
      const int got = static_cast<int>(std::lround(255 * common::LinearToSrgb(png->at(x, y, c))));
      worst = std::max(worst, std::abs(expected - got));
    }
    ++tested;
  }
  EXPECT_GT(tested, 1000);
  EXPECT_LE(worst, 1) << "8-bit sRGB levels between a vertex's albedo and its texel";
}

// Bakes a flat grid whose shading normals are `tilted`, reads the normal map back from PNG and
// reconstructs the world normal with the exported tangent frame, as a glTF viewer does.
void ExpectNormalRoundTrip(const Vector3d& ex, const Vector3d& ey, const Vector3d& tilted) {
  Mesh mesh = Grid(3, 3, Vector3d(0.2, -0.4, 0.1), ex, ey);
  for (Vector3d& n : mesh.normals) n = tilted.normalized();
  AtlasOptions ao;
  ao.size_px = 64;
  auto atlas = BuildAtlas(ao, mesh);
  ASSERT_TRUE(atlas.ok()) << atlas.status();
  ASSERT_EQ(atlas->num_charts, 1);
  const ExportMesh em = MakeExportMesh(*atlas, mesh);
  // Convention checks: T follows +u, B = cross(N, T) w follows -v (up in the image).
  const Vector3d n = em.normals[0].cast<double>();
  const Vector3d t = em.tangents[0].head<3>().cast<double>();
  const Vector3d b = n.cross(t) * em.tangents[0].w();
  EXPECT_NEAR(n.dot(ex.cross(ey).normalized()), 1.0, 1e-6);
  for (size_t i = 1; i < em.positions.size(); ++i) {
    const Vector3d dp = (em.positions[i] - em.positions[0]).cast<double>();
    const Vector2d duv = (em.uvs[i] - em.uvs[0]).cast<double>();
    if (std::abs(duv.x()) > 1e-3) {
      EXPECT_GT(dp.dot(t) * duv.x(), 0) << i;
    }
    if (std::abs(duv.y()) > 1e-3) {
      EXPECT_LT(dp.dot(b) * duv.y(), 0) << i;
    }
  }
  common::CancelToken cancel;
  auto baked =
      BakeTextures(BakeOptions(), *atlas, em, mesh, OneBasis(Rgb::Constant(0.5), 0.2), cancel);
  ASSERT_TRUE(baked.ok()) << baked.status();
  const fs::path dir = TestDir("normal_round_trip");
  ASSERT_TRUE(WriteDataPng((dir / "normal.png").string(), baked->normal).ok());
  auto png = common::ReadImage((dir / "normal.png").string());
  ASSERT_TRUE(png.ok()) << png.status();
  // The texel at the grid's centre vertex.
  const Vector2d uv =
      0.5 * (atlas->uv[atlas->triangles[0][0]] + atlas->uv[atlas->triangles.back()[1]]);
  const int x = static_cast<int>(uv.x() * 64), y = static_cast<int>(uv.y() * 64);
  Vector3d ts;
  for (int c = 0; c < 3; ++c) ts[c] = 2.0 * common::LinearToSrgb(png->at(x, y, c)) - 1.0;
  const Vector3d world = (t * ts.x() + b * ts.y() + n * ts.z()).normalized();
  const double err_deg =
      std::acos(std::clamp(world.dot(tilted.normalized()), -1.0, 1.0)) * 180 / std::numbers::pi;
  EXPECT_LT(err_deg, 0.5) << "tilt " << tilted.transpose();
}

TEST(Bake, NormalMapRoundTripsKnownTilts) {
  const double s = std::sin(20 * std::numbers::pi / 180), c = std::cos(20 * std::numbers::pi / 180);
  // Facing +z, tilted toward +x and toward -y.
  ExpectNormalRoundTrip(Vector3d::UnitX(), Vector3d::UnitY(), Vector3d(s, 0, c));
  ExpectNormalRoundTrip(Vector3d::UnitX(), Vector3d::UnitY(), Vector3d(0, -s, c));
  // Facing -y (another chart axis), tilted toward +z, and an oblique plane.
  ExpectNormalRoundTrip(Vector3d::UnitX(), Vector3d::UnitZ(), Vector3d(0, -c, s));
  ExpectNormalRoundTrip(
      Vector3d(0.6, 0.8, 0), Vector3d(0, 0.3, 0.95).normalized(),
      Vector3d(0.6, 0.8, 0).cross(Vector3d(0, 0.3, 0.95).normalized()).normalized() * c +
          Vector3d(0.6, 0.8, 0) * s);
}

TEST(Bake, DataPngStoresLevelsExactly) {
  FloatImage img = FloatImage::Filled(256, 1, 3, 0.f);
  for (int q = 0; q < 256; ++q) {
    for (int c = 0; c < 3; ++c) img.at(q, 0, c) = q / 255.f;
  }
  const fs::path dir = TestDir("data_png");
  ASSERT_TRUE(WriteDataPng((dir / "levels.png").string(), img).ok());
  auto back = common::ReadImage((dir / "levels.png").string());
  ASSERT_TRUE(back.ok());
  for (int q = 0; q < 256; ++q) {
    EXPECT_EQ(std::lround(255 * common::LinearToSrgb(back->at(q, 0, 1))), q);
  }
}

TEST(Bake, RoughnessTextureIsTheBlendOfFittedRoughness) {
  Mesh mesh = Grid(2, 2, Vector3d::Zero(), Vector3d::UnitX(), Vector3d::UnitY());
  common::Materials m = OneBasis(Rgb::Constant(0.5), 0.09);  // roughness 0.3
  AtlasOptions ao;
  ao.size_px = 32;
  auto atlas = BuildAtlas(ao, mesh);
  ASSERT_TRUE(atlas.ok());
  common::CancelToken cancel;
  auto baked = BakeTextures(BakeOptions(), *atlas, MakeExportMesh(*atlas, mesh), mesh, m, cancel);
  ASSERT_TRUE(baked.ok()) << baked.status();
  const Vector2d uv = atlas->uv[atlas->triangles[0][0]];
  const int x = static_cast<int>(uv.x() * 32), y = static_cast<int>(uv.y() * 32);
  EXPECT_NEAR(baked->metallic_roughness.at(x, y, 1), 0.3, 0.3 * 0.03);
  EXPECT_EQ(baked->metallic_roughness.at(x, y, 2), 0.f);  // metallic
}

TEST(Writers, ObjRereadsWithTheSameCounts) {
  const common::NativeModel truth = TinyTruth();
  AtlasOptions ao;
  ao.size_px = 256;
  auto atlas = BuildAtlas(ao, *truth.mesh);
  ASSERT_TRUE(atlas.ok());
  const ExportMesh em = MakeExportMesh(*atlas, *truth.mesh);
  const fs::path dir = TestDir("obj");
  ASSERT_TRUE(WriteObj(dir.string(), em).ok());
  auto s = ReadObjSummary((dir / "model.obj").string());
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->positions, em.positions.size());
  EXPECT_EQ(s->texcoords, em.positions.size());
  EXPECT_EQ(s->normals, em.positions.size());
  EXPECT_EQ(s->faces, truth.mesh->NumTriangles());
  EXPECT_TRUE(s->indices_in_range);
  EXPECT_EQ(s->mtllib, "model.mtl");
  EXPECT_TRUE(fs::exists(dir / "model.mtl"));
}

TEST(Writers, GlbHasValidContainerAndAccessors) {
  Mesh mesh = Grid(2, 1, Vector3d::Zero(), Vector3d::UnitX(), Vector3d::UnitY());
  AtlasOptions ao;
  ao.size_px = 16;
  auto atlas = BuildAtlas(ao, mesh);
  ASSERT_TRUE(atlas.ok());
  const ExportMesh em = MakeExportMesh(*atlas, mesh);
  TexturePngs pngs{"png-a", "png-bb", "png-ccc"};  // opaque bytes for the container test
  const fs::path path = TestDir("glb") / "m.glb";
  ASSERT_TRUE(WriteGlb(path.string(), em, pngs).ok());
  auto bytes = ReadFileBytes(path.string());
  ASSERT_TRUE(bytes.ok());
  ASSERT_GE(bytes->size(), 28u);
  uint32_t header[5];
  std::memcpy(header, bytes->data(), sizeof(header));
  EXPECT_EQ(header[0], 0x46546C67u);
  EXPECT_EQ(header[1], 2u);
  EXPECT_EQ(header[2], bytes->size());
  EXPECT_EQ(header[3] % 4, 0u);
  EXPECT_EQ(header[4], 0x4E4F534Au);
  const auto doc = nlohmann::json::parse(bytes->substr(20, header[3]));
  EXPECT_EQ(doc["asset"]["version"], "2.0");
  EXPECT_EQ(doc["accessors"][0]["count"], em.positions.size());
  EXPECT_EQ(doc["accessors"][4]["count"], 3 * em.triangles.size());
  EXPECT_EQ(doc["images"].size(), 3u);
  uint32_t bin_header[2];
  std::memcpy(bin_header, bytes->data() + 20 + header[3], 8);
  EXPECT_EQ(bin_header[1], 0x004E4942u);
  EXPECT_EQ(doc["buffers"][0]["byteLength"], bin_header[0]);
  EXPECT_EQ(20 + header[3] + 8 + bin_header[0], bytes->size());
}

// The glb's node rotation, applied to `v` (identity when the node has none).
Vector3d GlbNodeRotates(const std::string& glb_path, const Vector3d& v) {
  auto bytes = ReadFileBytes(glb_path);
  if (!bytes.ok()) return Vector3d::Zero();
  uint32_t json_length = 0;
  std::memcpy(&json_length, bytes->data() + 12, 4);
  const auto doc = nlohmann::json::parse(bytes->substr(20, json_length));
  const auto& node = doc["nodes"][0];
  if (!node.contains("rotation")) return v;
  const auto& q = node["rotation"];  // glTF: x, y, z, w
  return Eigen::Quaterniond(q[3].get<double>(), q[0].get<double>(), q[1].get<double>(),
                            q[2].get<double>()) *
         v;
}

// The glb stands upright in a glTF viewer (+Y up) whatever frame the model is in: its up comes
// from the photos, as with an SfM model, whose frame fixes none. The `tiny` truth is +z up; the
// same model turned so that its up is (0.3, -0.9, 0.3) (about COLMAP's -y) must come out the same.
TEST(Export, TheGlbIsUprightFromThePhotosUp) {
  auto scene = synth::PresetScene("tiny");
  ASSERT_TRUE(scene.ok());
  const fs::path dir = TestDir("upright");
  ASSERT_TRUE(synth::Synthesize(*scene, (dir / "capture").string()).ok());
  auto truth = common::ReadNativeModel((dir / "capture" / "truth").string());
  ASSERT_TRUE(truth.ok()) << truth.status();
  ExportOptions options;
  options.atlas.size_px = 128;
  options.write_obj = false;
  options.write_renders = false;
  common::CancelToken cancel;
  const Vector3d tilted_up = Vector3d(0.3, -0.9, 0.3).normalized();
  const Eigen::Quaterniond turn = Eigen::Quaterniond::FromTwoVectors(Vector3d::UnitZ(), tilted_up);
  for (const bool turned : {false, true}) {
    common::NativeModel model = *truth;
    if (turned) {
      for (Vector3d& p : model.mesh->positions) p = turn * p;
      for (Vector3d& n : model.mesh->normals) n = turn * n;
      for (auto& [id, image] : model.cameras->images) {
        image.cam_from_world = image.cam_from_world * common::Rigid3d{turn.conjugate(), {}};
      }
    }
    const fs::path out = dir / (turned ? "turned" : "as_is");
    ASSERT_TRUE(ExportModel(options, model, {}, out.string(), {}, cancel).ok());
    const Vector3d up = turned ? tilted_up : Vector3d::UnitZ();
    const Vector3d shown = GlbNodeRotates((out / "model.glb").string(), up);
    // Within the ~4 degrees that the shots' roll (8 degrees at most) allows.
    EXPECT_GT(shown.dot(Vector3d::UnitY()), std::cos(4 * std::numbers::pi / 180))
        << "turned " << turned << ": up shows as " << shown.transpose();
  }
}

TEST(Export, TinyCaptureHeldOutRendersMatchThePhotos) {
  auto scene = synth::PresetScene("tiny");
  ASSERT_TRUE(scene.ok());
  const fs::path dir = TestDir("tiny_capture");
  auto synth_summary = synth::Synthesize(*scene, (dir / "capture").string());
  ASSERT_TRUE(synth_summary.ok()) << synth_summary.status();
  auto truth = common::ReadNativeModel((dir / "capture" / "truth").string());
  ASSERT_TRUE(truth.ok()) << truth.status();

  ExportOptions options;
  options.atlas.size_px = 256;
  options.renders.max_width_px = 160;
  options.renders.light_frames = 2;
  options.renders.env_samples = 4;
  HeldOutPhotos photos;
  photos.photos_dir = (dir / "capture" / "photos").string();
  photos.test = {"IMG_0002.jpg", "IMG_0007.jpg", "missing.jpg"};
  std::vector<double> fractions;
  const common::Progress progress(
      [&](const common::ProgressEvent& e) { fractions.push_back(e.fraction); });
  common::CancelToken cancel;
  auto summary = ExportModel(options, *truth, photos, (dir / "out").string(), progress, cancel);
  ASSERT_TRUE(summary.ok()) << summary.status();
  for (const std::string& f : summary->files) EXPECT_TRUE(fs::exists(dir / "out" / f)) << f;
  for (const char* f : {"model.glb", "obj/model.obj", "obj/model.mtl", "obj/base_color.png",
                        "obj/metallic_roughness.png", "obj/normal.png", "renders/light_00.png",
                        "renders/light_01.png", "renders/sky.png"}) {
    EXPECT_TRUE(fs::exists(dir / "out" / f)) << f;
  }
  ASSERT_EQ(summary->renders.held_out.size(), 2u);
  ASSERT_EQ(summary->warnings.size(), 1u);  // the missing photo
  EXPECT_NE(summary->warnings[0].find("missing.jpg"), std::string::npos);
  for (const HeldOutRender& h : summary->renders.held_out) {
    // The truth rendered with the photo's EXIF exposure against the simulator's own photo (the
    // photos' exposures differ by 4x: IMG_0002 at half the base exposure, IMG_0007 at twice it,
    // ISO 200). What remains is sensor noise (read 0.002, shot noise ~0.028 at 0.8 and ISO 200),
    // JPEG at quality 92 (one 8-bit level is ~0.009 linear near white) and sub-pixel sampling at
    // highlights; measured 0.012 and 0.046. Ignoring the exposure would be off by 2x on at least
    // one of the two and give 0.1 and more (0.11 measured with the saturated pixels counted).
    EXPECT_LT(h.rmse, 0.06) << h.photo;
    EXPECT_LT(h.saturated_fraction, 0.9) << h.photo;
    EXPECT_GT(h.exposure, 0);
    auto panel = common::ReadImage((dir / "out" / "renders" / h.file).string());
    ASSERT_TRUE(panel.ok());
    EXPECT_EQ(panel->width, 3 * 160);
  }
  ASSERT_FALSE(fractions.empty());
  EXPECT_EQ(fractions.back(), 1.0);
  EXPECT_TRUE(std::is_sorted(fractions.begin(), fractions.end()));
  std::cout << ExportSummaryJson(*summary) << "\n";
}

TEST(Renders, SideBySideLeavesSaturatedPixelsOutOfTheRmse) {
  // 20 x 10: photo = render + 0.01 everywhere, except a clipped 4 x 4 block where the render is
  // far brighter than the photo can record.
  FloatImage photo = FloatImage::Filled(20, 10, 3, 0.41f);
  FloatImage render = FloatImage::Filled(20, 10, 3, 0.4f);
  const FloatImage coverage = FloatImage::Filled(20, 10, 1, 1.f);
  for (int y = 3; y < 7; ++y) {
    for (int x = 8; x < 12; ++x) {
      for (int c = 0; c < 3; ++c) {
        photo.at(x, y, c) = 1.f;
        render.at(x, y, c) = 3.f;
      }
    }
  }
  double rmse = -1, saturated = -1;
  const FloatImage panel = SideBySide(photo, render, coverage, 4.0, &rmse, &saturated);
  EXPECT_EQ(panel.width, 60);
  EXPECT_EQ(panel.height, 10);
  EXPECT_NEAR(rmse, 0.01, 1e-6);
  // The block grown by kSaturationMarginPx on each side: 8 x 8 of 200 pixels.
  const int side = 4 + 2 * kSaturationMarginPx;
  EXPECT_NEAR(saturated, side * side / 200.0, 1e-12);
  EXPECT_NEAR(panel.at(40 + 0, 0, 1), 0.04, 1e-6);  // |diff| x 4 outside the block
  EXPECT_EQ(panel.at(40 + 10, 5, 1), 0.f);          // marked (dim magenta) inside it
  EXPECT_GT(panel.at(40 + 10, 5, 0), 0.f);
}

TEST(Export, CancelledAndInvalidInputs) {
  const common::NativeModel truth = TinyTruth();
  common::CancelToken cancel;
  cancel.Cancel();
  ExportOptions options;
  options.atlas.size_px = 64;
  const fs::path dir = TestDir("cancel");
  auto r = ExportModel(options, truth, {}, dir.string(), common::Progress(), cancel);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kCancelled);
  common::CancelToken live;
  common::NativeModel no_materials = truth;
  no_materials.materials.reset();
  EXPECT_EQ(ExportModel(options, no_materials, {}, dir.string(), common::Progress(), live)
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
  options.renders.diff_scale = 0;
  EXPECT_NE(options.Check().message().find("renders.diff_scale"), std::string::npos);
}

TEST(Export, SplitJsonTestNames) {
  const fs::path dir = TestDir("split");
  std::ofstream(dir / "split.json") << R"({"train": ["a.jpg"], "test": ["b.jpg", "c.jpg"]})";
  auto test = ReadSplitTest((dir / "split.json").string());
  ASSERT_TRUE(test.ok()) << test.status();
  EXPECT_EQ(*test, (std::vector<std::string>{"b.jpg", "c.jpg"}));
  std::ofstream(dir / "bad.json") << R"({"test": [1]})";
  EXPECT_EQ(ReadSplitTest((dir / "bad.json").string()).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ReadSplitTest((dir / "none.json").string()).status().code(),
            absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace svbrdf::worker
