#include "common/mesh/mesh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <set>
#include <utility>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace svbrdf::common {
namespace {

using ::testing::HasSubstr;

// Regular icosahedron inscribed in the unit sphere, faces counter-clockwise seen from outside.
Mesh MakeIcosahedron() {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  Mesh mesh;
  mesh.positions = {{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
                    {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  for (Eigen::Vector3d& p : mesh.positions) p.normalize();
  mesh.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                    {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                    {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                    {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  return mesh;
}

// Icosahedron subdivided `levels` times with every vertex pushed onto the sphere of `radius`.
Mesh MakeIcosphere(int levels, double radius = 1.0) {
  Mesh mesh = MakeIcosahedron();
  for (int i = 0; i < levels; ++i) mesh = SubdivideMidpoint(mesh);
  for (Eigen::Vector3d& p : mesh.positions) p = radius * p.normalized();
  return mesh;
}

// Tetrahedron with corners at `origin` + unit axes, faces outward.
Mesh MakeTetrahedron(const Eigen::Vector3d& origin) {
  Mesh mesh;
  mesh.positions = {origin, origin + Eigen::Vector3d::UnitX(), origin + Eigen::Vector3d::UnitY(),
                    origin + Eigen::Vector3d::UnitZ()};
  mesh.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return mesh;
}

// Concatenates b after a (same property layout assumed).
Mesh Concatenate(const Mesh& a, const Mesh& b) {
  Mesh out = a;
  const int offset = static_cast<int>(a.NumVertices());
  out.positions.insert(out.positions.end(), b.positions.begin(), b.positions.end());
  out.normals.insert(out.normals.end(), b.normals.begin(), b.normals.end());
  for (const Eigen::Vector3i& t : b.triangles) {
    out.triangles.push_back(t + Eigen::Vector3i::Constant(offset));
  }
  for (size_t p = 0; p < out.vertex_properties.size(); ++p) {
    const std::vector<float>& values = b.vertex_properties[p].values;
    out.vertex_properties[p].values.insert(out.vertex_properties[p].values.end(), values.begin(),
                                           values.end());
  }
  return out;
}

// Undirected edge -> number of triangles using it.
std::map<std::pair<int, int>, int> EdgeUse(const Mesh& mesh) {
  std::map<std::pair<int, int>, int> use;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      const int a = t[k], b = t[(k + 1) % 3];
      ++use[{std::min(a, b), std::max(a, b)}];
    }
  }
  return use;
}

// Smallest interior angle of any triangle, in degrees.
double MinAngleDegrees(const Mesh& mesh) {
  double min_angle = 180.0;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& p = mesh.positions[t[k]];
      const Eigen::Vector3d u = mesh.positions[t[(k + 1) % 3]] - p;
      const Eigen::Vector3d v = mesh.positions[t[(k + 2) % 3]] - p;
      const double angle = std::atan2(u.cross(v).norm(), u.dot(v)) * 180.0 / std::numbers::pi;
      min_angle = std::min(min_angle, angle);
    }
  }
  return min_angle;
}

// Every edge shared by exactly two triangles and V - E + F = 2: a closed genus-0 surface.
void ExpectClosedSphereTopology(const Mesh& mesh) {
  const auto use = EdgeUse(mesh);
  for (const auto& [edge, count] : use) {
    ASSERT_EQ(count, 2) << "edge " << edge.first << "-" << edge.second;
  }
  const long euler = static_cast<long>(mesh.NumVertices()) - static_cast<long>(use.size()) +
                     static_cast<long>(mesh.NumTriangles());
  EXPECT_EQ(euler, 2);
}

TEST(MeshTest, IcosahedronFixtureIsOutwardAndValid) {
  const Mesh mesh = MakeIcosahedron();
  ASSERT_TRUE(mesh.Validate().ok());
  for (int t = 0; t < static_cast<int>(mesh.NumTriangles()); ++t) {
    const Eigen::Vector3i& f = mesh.triangles[t];
    const Eigen::Vector3d centroid =
        (mesh.positions[f[0]] + mesh.positions[f[1]] + mesh.positions[f[2]]) / 3.0;
    EXPECT_GT(FaceNormalScaled(mesh, t).dot(centroid), 0.0) << "triangle " << t;
  }
  ExpectClosedSphereTopology(mesh);
}

TEST(MeshTest, ValidateNamesTheFirstViolation) {
  Mesh mesh = MakeTetrahedron(Eigen::Vector3d::Zero());
  EXPECT_TRUE(mesh.Validate().ok());

  Mesh bad_index = mesh;
  bad_index.triangles[2][1] = 4;
  EXPECT_THAT(bad_index.Validate().message(), HasSubstr("triangle 2 refers to vertex 4"));
  bad_index.triangles[2][1] = -1;
  EXPECT_FALSE(bad_index.Validate().ok());

  Mesh bad_normals = mesh;
  bad_normals.normals.assign(3, Eigen::Vector3d::UnitZ());
  EXPECT_THAT(bad_normals.Validate().message(), HasSubstr("3 normals for 4 vertices"));

  Mesh bad_position = mesh;
  bad_position.positions[1].y() = std::nan("");
  EXPECT_THAT(bad_position.Validate().message(), HasSubstr("vertex 1"));

  Mesh bad_property = mesh;
  bad_property.vertex_properties.push_back({"w0", {1.f, 2.f}});
  EXPECT_THAT(bad_property.Validate().message(), HasSubstr("'w0' has 2 values for 4 vertices"));

  Mesh duplicate = mesh;
  duplicate.vertex_properties.push_back({"w0", std::vector<float>(4, 0.f)});
  duplicate.vertex_properties.push_back({"w0", std::vector<float>(4, 0.f)});
  EXPECT_THAT(duplicate.Validate().message(), HasSubstr("twice"));
}

TEST(MeshTest, FindProperty) {
  Mesh mesh = MakeTetrahedron(Eigen::Vector3d::Zero());
  mesh.vertex_properties.push_back({"w0", std::vector<float>(4, 0.25f)});
  ASSERT_NE(mesh.FindProperty("w0"), nullptr);
  EXPECT_EQ(mesh.FindProperty("w0")->values[3], 0.25f);
  EXPECT_EQ(mesh.FindProperty("w1"), nullptr);
  const Mesh& const_mesh = mesh;
  EXPECT_EQ(const_mesh.FindProperty("w0"), &mesh.vertex_properties[0]);
}

TEST(MeshTest, TetrahedronAreaAndBoundingBox) {
  const Mesh mesh = MakeTetrahedron(Eigen::Vector3d(1, 2, 3));
  // Three right triangles of area 1/2 and an equilateral one with side sqrt(2).
  EXPECT_NEAR(SurfaceArea(mesh), 1.5 + std::sqrt(3.0) / 2.0, 1e-12);
  const Aabb box = BoundingBox(mesh);
  EXPECT_TRUE(box.min.isApprox(Eigen::Vector3d(1, 2, 3)));
  EXPECT_TRUE(box.max.isApprox(Eigen::Vector3d(2, 3, 4)));
  EXPECT_TRUE(box.Diagonal().isApprox(Eigen::Vector3d::Ones()));
  // An empty box is inverted, so that growing it by any point gives that point.
  const Aabb empty = BoundingBox(Mesh{});
  EXPECT_GT(empty.min.x(), empty.max.x());
}

TEST(MeshTest, IcosphereAreaApproachesFourPi) {
  // An inscribed polyhedron's area falls short of the sphere's by O(h^2): the error must shrink
  // by about 4x per subdivision level (we require > 3x) and stay below the sphere's area.
  double previous_error = 4 * std::numbers::pi;
  for (int level = 0; level <= 4; ++level) {
    const double error = 4 * std::numbers::pi - SurfaceArea(MakeIcosphere(level));
    EXPECT_GT(error, 0.0) << "level " << level;
    EXPECT_LT(error, previous_error / 3.0) << "level " << level;
    previous_error = error;
  }
  // Level 4 (5120 triangles, edges ~0.055): within 0.2 % of 4 pi.
  EXPECT_NEAR(SurfaceArea(MakeIcosphere(4)), 4 * std::numbers::pi, 0.002 * 4 * std::numbers::pi);
}

// Largest angle (radians) between a vertex normal and the radius through the vertex.
double MaxNormalDeviationFromRadius(const Mesh& mesh) {
  const std::vector<Eigen::Vector3d> normals = ComputeVertexNormals(mesh);
  EXPECT_EQ(normals.size(), mesh.NumVertices());
  double max_angle = 0.0;
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    EXPECT_NEAR(normals[v].norm(), 1.0, 1e-12);
    const double cosine = std::clamp(normals[v].dot(mesh.positions[v].normalized()), -1.0, 1.0);
    max_angle = std::max(max_angle, std::acos(cosine));
  }
  return max_angle;
}

TEST(MeshTest, VertexNormalsOfSphereAreRadial) {
  // The fans of a projected icosphere are slightly asymmetric, so the area-weighted normal
  // deviates from the radius by a first-order term in the edge length: measured 0.50 degrees at
  // level 3 (edges ~0.16 rad), 0.26 at level 4. We require < 1 degree at level 3 and a
  // deviation that shrinks with refinement (by at least 1/3 per level).
  const double level3 = MaxNormalDeviationFromRadius(MakeIcosphere(3));
  const double level4 = MaxNormalDeviationFromRadius(MakeIcosphere(4));
  EXPECT_LT(level3, 1.0 * std::numbers::pi / 180.0);
  EXPECT_LT(level4, level3 * 2.0 / 3.0);
  // On the regular icosahedron itself every fan is symmetric: the normal is exactly radial.
  EXPECT_LT(MaxNormalDeviationFromRadius(MakeIcosahedron()), 1e-12);
}

TEST(MeshTest, VertexNormalOfIsolatedVertexIsPlusZ) {
  Mesh mesh = MakeTetrahedron(Eigen::Vector3d::Zero());
  mesh.positions.emplace_back(5, 5, 5);  // not used by any triangle
  const std::vector<Eigen::Vector3d> normals = ComputeVertexNormals(mesh);
  EXPECT_EQ(normals[4], Eigen::Vector3d::UnitZ());
  // Corner 0 sees three axis-aligned faces: its normal is -(1,1,1)/sqrt(3).
  EXPECT_TRUE(normals[0].isApprox(-Eigen::Vector3d::Ones().normalized(), 1e-12));
}

TEST(MeshTest, ConnectedComponentsOfTwoTetrahedra) {
  const Mesh small = MakeTetrahedron(Eigen::Vector3d::Zero());
  const Mesh big = SubdivideMidpoint(MakeTetrahedron(Eigen::Vector3d(10, 0, 0)));
  Mesh both = Concatenate(small, big);
  std::vector<int> labels;
  EXPECT_EQ(ConnectedComponents(both, &labels), 2);
  ASSERT_EQ(labels.size(), both.NumVertices());
  for (size_t v = 0; v < both.NumVertices(); ++v) {
    EXPECT_EQ(labels[v], v < small.NumVertices() ? 0 : 1) << "vertex " << v;
  }
  // An unreferenced vertex is a component of its own; nullptr labels are allowed.
  both.positions.emplace_back(0, 0, 100);
  EXPECT_EQ(ConnectedComponents(both, nullptr), 3);
}

TEST(MeshTest, LargestComponentKeepsTheBiggerOneWithItsAttributes) {
  Mesh big = SubdivideMidpoint(MakeTetrahedron(Eigen::Vector3d(10, 0, 0)));
  big.normals = ComputeVertexNormals(big);
  big.vertex_properties.push_back({"w0", std::vector<float>(big.NumVertices(), 0.75f)});
  Mesh small = MakeTetrahedron(Eigen::Vector3d::Zero());
  small.normals = ComputeVertexNormals(small);
  small.vertex_properties.push_back({"w0", std::vector<float>(small.NumVertices(), 0.25f)});
  // Small first, so that keeping the first component would be wrong.
  Mesh both = Concatenate(small, big);
  both.positions.emplace_back(0, 0, 100);  // an isolated vertex to be dropped
  both.normals.emplace_back(Eigen::Vector3d::UnitZ());
  both.vertex_properties[0].values.push_back(0.f);

  const Mesh largest = LargestComponent(both);
  ASSERT_TRUE(largest.Validate().ok());
  EXPECT_EQ(largest.NumTriangles(), big.NumTriangles());
  EXPECT_EQ(largest.NumVertices(), big.NumVertices());
  EXPECT_NEAR(SurfaceArea(largest), SurfaceArea(big), 1e-12);
  ASSERT_EQ(largest.normals.size(), largest.NumVertices());
  ASSERT_EQ(largest.vertex_properties.size(), 1u);
  for (size_t v = 0; v < largest.NumVertices(); ++v) {
    EXPECT_GE(largest.positions[v].x(), 10.0);
    EXPECT_EQ(largest.vertex_properties[0].values[v], 0.75f);
  }
  // Normals still belong to their vertices: recomputing them gives the same vectors.
  const std::vector<Eigen::Vector3d> recomputed = ComputeVertexNormals(largest);
  for (size_t v = 0; v < largest.NumVertices(); ++v) {
    EXPECT_TRUE(largest.normals[v].isApprox(recomputed[v], 1e-12)) << "vertex " << v;
  }
}

TEST(MeshTest, SubdivisionQuadruplesTrianglesAndInterpolatesProperties) {
  Mesh mesh = MakeIcosphere(1);
  mesh.normals = ComputeVertexNormals(mesh);
  // A property linear in position must come out exactly linear at the edge midpoints.
  auto linear = [](const Eigen::Vector3d& p) { return 0.5 + 0.25 * p.x() - 0.125 * p.z(); };
  VertexProperty w0{"w0", {}};
  for (const Eigen::Vector3d& p : mesh.positions) w0.values.push_back(linear(p));
  mesh.vertex_properties.push_back(w0);

  const Mesh fine = SubdivideMidpoint(mesh);
  ASSERT_TRUE(fine.Validate().ok());
  EXPECT_EQ(fine.NumTriangles(), 4 * mesh.NumTriangles());
  // Closed mesh: one new vertex per edge, E = 3F/2.
  EXPECT_EQ(fine.NumVertices(), mesh.NumVertices() + 3 * mesh.NumTriangles() / 2);
  ExpectClosedSphereTopology(fine);
  // Midpoint subdivision does not move the surface.
  EXPECT_NEAR(SurfaceArea(fine), SurfaceArea(mesh), 1e-12);
  // Old vertices keep their data; new ones get the average (float rounding only).
  for (size_t v = 0; v < fine.NumVertices(); ++v) {
    EXPECT_NEAR(fine.vertex_properties[0].values[v], linear(fine.positions[v]), 1e-6);
    EXPECT_NEAR(fine.normals[v].norm(), 1.0, 1e-12);
  }
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    EXPECT_EQ(fine.positions[v], mesh.positions[v]);
    EXPECT_EQ(fine.normals[v], mesh.normals[v]);
  }
}

TEST(MeshTest, MeanEdgeLength) {
  Mesh triangle;
  triangle.positions = {{0, 0, 0}, {2, 0, 0}, {1, std::sqrt(3.0), 0}};
  triangle.triangles = {{0, 1, 2}};
  EXPECT_NEAR(MeanEdgeLength(triangle), 2.0, 1e-12);
  EXPECT_EQ(MeanEdgeLength(Mesh{}), 0.0);
  // Icosahedron in the unit sphere: edge = 4 / sqrt(10 + 2 sqrt 5).
  EXPECT_NEAR(MeanEdgeLength(MakeIcosahedron()), 4.0 / std::sqrt(10.0 + 2.0 * std::sqrt(5.0)),
              1e-12);
}

// Sphere of radius 1 with radial normals and two properties: w0 linear in z, w1 = 1 - w0.
Mesh MakeAttributedSphere(int levels) {
  Mesh mesh = MakeIcosphere(levels);
  mesh.normals = mesh.positions;
  VertexProperty w0{"w0", {}}, w1{"w1", {}};
  for (const Eigen::Vector3d& p : mesh.positions) {
    w0.values.push_back(static_cast<float>(0.5 + 0.5 * p.z()));
    w1.values.push_back(static_cast<float>(0.5 - 0.5 * p.z()));
  }
  mesh.vertex_properties = {w0, w1};
  return mesh;
}

// Checks a remesh of the unit sphere `input` by `options`; the overload below uses the default
// options at a given target edge.
void ExpectGoodSphereRemesh(const Mesh& input, const RemeshOptions& options) {
  const double target = options.target_edge_m;
  const absl::StatusOr<Mesh> result = RemeshToEdgeLength(input, options);
  ASSERT_TRUE(result.ok()) << result.status();
  const Mesh& mesh = *result;
  ASSERT_TRUE(mesh.Validate().ok()) << mesh.Validate();
  ExpectClosedSphereTopology(mesh);
  EXPECT_NEAR(MeanEdgeLength(mesh), target, 0.2 * target);
  for (const Eigen::Vector3d& p : mesh.positions) EXPECT_NEAR(p.norm(), 1.0, 0.02);
  // Degeneracy: no sliver; isotropic remeshing keeps angles well away from 0 (typically > 25
  // degrees), so 10 degrees is a safe floor.
  EXPECT_GT(MinAngleDegrees(mesh), 10.0);
  for (int t = 0; t < static_cast<int>(mesh.NumTriangles()); ++t) {
    const Eigen::Vector3i& f = mesh.triangles[t];
    const Eigen::Vector3d centroid =
        (mesh.positions[f[0]] + mesh.positions[f[1]] + mesh.positions[f[2]]) / 3.0;
    ASSERT_GT(FaceNormalScaled(mesh, t).dot(centroid), 0.0) << "triangle " << t << " flipped";
  }
  // The surface is kept: area within 2 % of the input's.
  EXPECT_NEAR(SurfaceArea(mesh), SurfaceArea(input), 0.02 * SurfaceArea(input));
  // Attributes are interpolated from the input at the new vertices' positions: normals stay
  // radial (the input's are) and w0 stays linear in z (exact on the input vertices; off by the
  // flat-facet sag of <0.5 % of the radius elsewhere), w0 + w1 = 1 exactly up to float rounding.
  ASSERT_EQ(mesh.normals.size(), mesh.NumVertices());
  ASSERT_EQ(mesh.vertex_properties.size(), 2u);
  EXPECT_EQ(mesh.vertex_properties[0].name, "w0");
  EXPECT_EQ(mesh.vertex_properties[1].name, "w1");
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    const Eigen::Vector3d radial = mesh.positions[v].normalized();
    EXPECT_NEAR(mesh.normals[v].norm(), 1.0, 1e-9);
    EXPECT_GT(mesh.normals[v].dot(radial), std::cos(2.0 * std::numbers::pi / 180.0))
        << "vertex " << v;
    const float w0 = mesh.vertex_properties[0].values[v];
    const float w1 = mesh.vertex_properties[1].values[v];
    EXPECT_NEAR(w0, 0.5 + 0.5 * radial.z(), 0.01) << "vertex " << v;
    EXPECT_NEAR(w0 + w1, 1.0, 1e-5);
  }
}

void ExpectGoodSphereRemesh(const Mesh& input, double target) {
  RemeshOptions options;
  options.target_edge_m = target;
  ExpectGoodSphereRemesh(input, options);
}

// Fraction of the vertices with six neighbours.
double ValenceSixFraction(const Mesh& mesh) {
  std::vector<int> valence(mesh.NumVertices(), 0);
  for (const auto& [edge, count] : EdgeUse(mesh)) {
    ++valence[edge.first];
    ++valence[edge.second];
  }
  return static_cast<double>(std::count(valence.begin(), valence.end(), 6)) / valence.size();
}

TEST(RemeshTest, SemiRegularSphereHasValenceSixAlmostEverywhere) {
  // An irregular start: the level-4 sphere coarsened isotropically (about 80% valence 6).
  const absl::StatusOr<Mesh> irregular = RemeshToEdgeLength(MakeAttributedSphere(4), 0.13);
  ASSERT_TRUE(irregular.ok()) << irregular.status();
  RemeshOptions options;
  options.target_edge_m = 0.05;
  options.subdivision_levels = 2;
  ExpectGoodSphereRemesh(*irregular, options);
  const absl::StatusOr<Mesh> isotropic = RemeshToEdgeLength(*irregular, 0.05);
  const absl::StatusOr<Mesh> semi_regular = RemeshToEdgeLength(*irregular, options);
  ASSERT_TRUE(isotropic.ok() && semi_regular.ok());
  // Only the coarse mesh's vertices (1 in 16) can have another valence.
  EXPECT_LT(ValenceSixFraction(*isotropic), 0.9);
  EXPECT_GT(ValenceSixFraction(*semi_regular), 0.97);
}

TEST(RemeshTest, RefinesSphereToTargetEdge) {
  // Input edges ~0.16 (level 3); target 0.08 forces splits everywhere.
  ExpectGoodSphereRemesh(MakeAttributedSphere(3), 0.08);
}

TEST(RemeshTest, CoarsensSphereToTargetEdge) {
  // Input edges ~0.055 (level 4); target 0.2 forces many collapses.
  ExpectGoodSphereRemesh(MakeAttributedSphere(4), 0.2);
}

TEST(RemeshTest, KeepsAlreadyUniformSphere) {
  const Mesh input = MakeAttributedSphere(3);
  ExpectGoodSphereRemesh(input, MeanEdgeLength(input));
}

// Unit square in the z = 0 plane as an n x n grid of quads, each cut into two triangles.
Mesh MakeGrid(int n) {
  Mesh mesh;
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) mesh.positions.emplace_back(double(i) / n, double(j) / n, 0.0);
  }
  auto index = [n](int i, int j) { return j * (n + 1) + i; };
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      mesh.triangles.emplace_back(index(i, j), index(i + 1, j), index(i + 1, j + 1));
      mesh.triangles.emplace_back(index(i, j), index(i + 1, j + 1), index(i, j + 1));
    }
  }
  return mesh;
}

TEST(RemeshTest, OpenPlaneKeepsBoundaryFixed) {
  const Mesh input = MakeGrid(8);  // edges 0.125 (diagonals 0.18)
  const double target = 0.05;
  const absl::StatusOr<Mesh> result = RemeshToEdgeLength(input, target);
  ASSERT_TRUE(result.ok()) << result.status();
  const Mesh& mesh = *result;
  ASSERT_TRUE(mesh.Validate().ok());
  EXPECT_NEAR(MeanEdgeLength(mesh), target, 0.2 * target);
  EXPECT_GT(MinAngleDegrees(mesh), 10.0);
  // Boundary vertices never move and new ones only appear on boundary edges, so the square is
  // kept exactly: every vertex is in the plane, inside the square, and the area is 1.
  for (const Eigen::Vector3d& p : mesh.positions) {
    EXPECT_EQ(p.z(), 0.0);
    EXPECT_GE(p.x(), 0.0);
    EXPECT_LE(p.x(), 1.0);
    EXPECT_GE(p.y(), 0.0);
    EXPECT_LE(p.y(), 1.0);
  }
  EXPECT_NEAR(SurfaceArea(mesh), 1.0, 1e-9);
  for (int t = 0; t < static_cast<int>(mesh.NumTriangles()); ++t) {
    EXPECT_GT(FaceNormalScaled(mesh, t).z(), 0.0) << "triangle " << t << " flipped";
  }
  // Every input boundary vertex is still there.
  for (const Eigen::Vector3d& p : input.positions) {
    if (p.x() != 0.0 && p.x() != 1.0 && p.y() != 0.0 && p.y() != 1.0) continue;
    EXPECT_TRUE(std::any_of(mesh.positions.begin(), mesh.positions.end(),
                            [&](const Eigen::Vector3d& q) { return q == p; }))
        << "lost boundary vertex " << p.transpose();
  }
  // One connected disc: every edge used once (boundary) or twice, Euler characteristic 1.
  const auto use = EdgeUse(mesh);
  for (const auto& [edge, count] : use) ASSERT_TRUE(count == 1 || count == 2);
  EXPECT_EQ(static_cast<long>(mesh.NumVertices()) - static_cast<long>(use.size()) +
                static_cast<long>(mesh.NumTriangles()),
            1);
}

// Axis-aligned cube of side 1 centred at the origin, faces outward, subdivided `levels` times.
Mesh MakeCube(int levels) {
  Mesh mesh;
  for (int i = 0; i < 8; ++i) {
    mesh.positions.emplace_back((i & 1) - 0.5, ((i >> 1) & 1) - 0.5, ((i >> 2) & 1) - 0.5);
  }
  mesh.triangles = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                    {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
  for (int i = 0; i < levels; ++i) mesh = SubdivideMidpoint(mesh);
  return mesh;
}

TEST(RemeshTest, CubeKeepsCreasesAndCorners) {
  const Mesh input = MakeCube(2);  // 192 triangles, edges 0.25 (diagonals 0.35)
  ASSERT_NEAR(SurfaceArea(input), 6.0, 1e-12);
  const double target = 0.1;
  const absl::StatusOr<Mesh> result = RemeshToEdgeLength(input, target);
  ASSERT_TRUE(result.ok()) << result.status();
  const Mesh& mesh = *result;
  ASSERT_TRUE(mesh.Validate().ok());
  ExpectClosedSphereTopology(mesh);
  EXPECT_NEAR(MeanEdgeLength(mesh), target, 0.2 * target);
  EXPECT_GT(MinAngleDegrees(mesh), 10.0);
  // Crease edges (normals 90 degrees apart) are kept: every vertex stays on the cube's surface,
  // the corners stay, and the area is kept to 0.5 %.
  for (const Eigen::Vector3d& p : mesh.positions) {
    EXPECT_NEAR(p.cwiseAbs().maxCoeff(), 0.5, 1e-9) << p.transpose();
  }
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d& corner = input.positions[i];
    EXPECT_TRUE(std::any_of(mesh.positions.begin(), mesh.positions.end(),
                            [&](const Eigen::Vector3d& q) { return q == corner; }))
        << "lost corner " << corner.transpose();
  }
  EXPECT_NEAR(SurfaceArea(mesh), 6.0, 0.005 * 6.0);
}

TEST(RemeshTest, CreaseDetectionOffStillKeepsVerticesOnTheInput) {
  // Without creases the cube's edges get rounded off (chords across them), but every vertex is
  // still projected onto the input surface and the mesh stays closed and valid.
  RemeshOptions options;
  options.target_edge_m = 0.1;
  options.crease_angle_deg = 180.0;
  const absl::StatusOr<Mesh> result = RemeshToEdgeLength(MakeCube(2), options);
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_TRUE(result->Validate().ok());
  ExpectClosedSphereTopology(*result);
  for (const Eigen::Vector3d& p : result->positions) {
    EXPECT_NEAR(p.cwiseAbs().maxCoeff(), 0.5, 1e-9) << p.transpose();
  }
  EXPECT_LT(SurfaceArea(*result), 6.0);
  EXPECT_GT(SurfaceArea(*result), 0.95 * 6.0);
}

TEST(RemeshTest, OptionsValidateNamesTheField) {
  RemeshOptions options;
  EXPECT_THAT(options.Validate().message(), HasSubstr("target_edge_m"));
  options.target_edge_m = 0.1;
  EXPECT_TRUE(options.Validate().ok());
  options.iterations = 0;
  EXPECT_THAT(options.Validate().message(), HasSubstr("iterations"));
  options.iterations = 5;
  options.crease_angle_deg = 0.0;
  EXPECT_THAT(options.Validate().message(), HasSubstr("crease_angle_deg"));
  EXPECT_THAT(RemeshToEdgeLength(MakeCube(0), options).status().message(),
              HasSubstr("crease_angle_deg"));
  options.crease_angle_deg = 60.0;
  options.subdivision_levels = 5;
  EXPECT_THAT(options.Validate().message(), HasSubstr("subdivision_levels"));
}

TEST(RemeshTest, HugeTargetOnTetrahedronKeepsAValidClosedMesh) {
  // No collapse is possible without destroying the solid: the result must stay a tetrahedron.
  const Mesh input = MakeTetrahedron(Eigen::Vector3d::Zero());
  const absl::StatusOr<Mesh> result = RemeshToEdgeLength(input, 10.0);
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_TRUE(result->Validate().ok());
  EXPECT_EQ(result->NumTriangles(), 4u);
  ExpectClosedSphereTopology(*result);
  EXPECT_NEAR(SurfaceArea(*result), SurfaceArea(input), 1e-9);
}

TEST(RemeshTest, RejectsBadArguments) {
  const Mesh sphere = MakeIcosphere(1);
  for (double target : {0.0, -0.1, std::nan("")}) {
    const absl::StatusOr<Mesh> result = RemeshToEdgeLength(sphere, target);
    EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument) << target;
    EXPECT_THAT(result.status().message(), HasSubstr("target edge"));
  }
  EXPECT_EQ(RemeshToEdgeLength(sphere, 0.1, 0).status().code(), absl::StatusCode::kInvalidArgument);
  Mesh broken = sphere;
  broken.triangles[0][0] = 1000;
  const absl::StatusOr<Mesh> result = RemeshToEdgeLength(broken, 0.1);
  EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(result.status().message(), HasSubstr("refers to vertex 1000"));
  EXPECT_FALSE(RemeshToEdgeLength(Mesh{}, 0.1).ok());
  // A target that would need billions of triangles is refused rather than run out of memory.
  EXPECT_THAT(RemeshToEdgeLength(sphere, 1e-6).status().message(), HasSubstr("longer target"));
}

}  // namespace
}  // namespace svbrdf::common
