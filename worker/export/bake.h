// Baking the per-vertex SVBRDF of a native model into the textures of a glTF metallic-roughness
// material (a result's model.glb and obj/), over the UV atlas of atlas.h.
//
// What each texture holds (all values per texel, interpolated barycentrically from the atlas
// triangle's three vertices, i.e. exactly what a rasteriser would interpolate):
// - base colour: the blended diffuse albedo sum_b w_b rho_d,b (linear RGB here; sRGB in the PNG).
// - metallic-roughness (glTF layout: G = roughness, B = metallic, R unused = 0; linear):
//   roughness sum_b w_b r_b with r_b = sqrt(alpha_b), alpha_b the GGX width least-squares fitted
//   to basis b's tabulated lobe (FitGgx below; glTF's alpha is roughness squared). Roughness is
//   blended rather than alpha because it is the perceptually linear parameter glTF viewers
//   interpolate. Metallic is 0: our bases are dielectrics (a coloured diffuse term plus an
//   uncoloured-or-weak specular lobe, Schlick f0 = 0.04 in the native model), which is what
//   metallic 0 means in glTF; the lobe's absolute scale has no place in the core material.
// - normal: the shading normal in the tangent frame (T, B, N) that glTF viewers rebuild from the
//   NORMAL and TANGENT attributes: N = normalize(interpolated vertex normal), T = the
//   interpolated tangent made orthogonal to N, B = cross(N, T) * tangent.w; stored as
//   (x, y, z) * 0.5 + 0.5 (linear). The tangent is dP/du and B points along -dP/dv (toward the
//   top of the image, as glTF's +Y-up normal maps expect with its v-down texture coordinates).
//
// Texels whose centre lies in a triangle take that triangle's values; texels a triangle touches
// (within 0.75 texel) but whose centre lies outside get the value at the nearest point of the
// triangle, so that slivers and tiny charts are never empty; then `dilation_px` rounds of
// dilation fill the gutters from their filled neighbours (so bilinear filtering and mipmaps see
// the chart's own colours).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "absl/status/statusor.h"
#include "common/brdf/brdf.h"
#include "common/image/float_image.h"
#include "common/mesh/mesh.h"
#include "common/progress/progress.h"
#include "worker/export/atlas.h"

namespace svbrdf::worker {

// A GGX lobe fitted to a tabulated one: T(theta_h) ~ scale * D_ggx(theta_h; alpha).
struct GgxFit {
  double alpha = 1;    // GGX width, in [kMinAlpha, 1]; glTF roughness = sqrt(alpha)
  double scale = 0;    // luminance scale of the fitted lobe (F(0) x specular fraction)
  double rms_rel = 0;  // RMS residual / RMS of the table (0 = exact)
  bool empty = false;  // the table is all zero: no specular lobe, alpha = 1 by convention
};
inline constexpr double kMinAlpha = 1e-3;

// Least-squares fit of scale and alpha to the luminance of basis.specular over the model's
// bins: for each alpha the best scale is linear, alpha is found by a log-spaced search over
// [kMinAlpha, 1] refined by golden section. Deterministic; ~50 us for 90 bins.
GgxFit FitGgx(const common::BasisBrdf& basis, const common::LobeModel& model);

// The atlas mesh with its vertex attributes, ready for glTF/OBJ: positions (m), geometric unit
// normals (area-weighted over the source mesh, so smooth across seams), unit tangents with the
// handedness in w (+1 or -1), glTF UVs.
struct ExportMesh {
  std::vector<Eigen::Vector3f> positions;
  std::vector<Eigen::Vector3f> normals;
  std::vector<Eigen::Vector4f> tangents;
  std::vector<Eigen::Vector2f> uvs;
  std::vector<Eigen::Vector3i> triangles;  // over these vertices
};

// Builds the vertex attributes of `atlas` (built from `mesh`). Tangents are accumulated per atlas
// vertex from its triangles' dP/du (area-weighted), made orthogonal to the normal; a vertex with
// no usable UV gradient gets any unit vector orthogonal to its normal.
ExportMesh MakeExportMesh(const AtlasMesh& atlas, const common::Mesh& mesh);

struct BakeOptions {
  // Rounds of gutter dilation (each fills texels next to filled ones); in [0, 64]. Use at least
  // the atlas gutter.
  int dilation_px = 2;
  absl::Status Check() const;
};

// The three textures, size_px x size_px, 3 channels, linear values in [0, 1] (see above).
struct BakedTextures {
  common::FloatImage base_color;          // linear RGB albedo
  common::FloatImage metallic_roughness;  // (0, roughness, metallic)
  common::FloatImage normal;              // encoded tangent-space normal
  std::vector<GgxFit> fits;               // per basis
  double filled_fraction = 0;             // texels covered before dilation / all texels
};

// Bakes the textures of `mesh` (weights w0..w{B-1} and shading normals; a mesh without shading
// normals gets a flat normal map) with `materials` over `atlas`/`export_mesh` (from
// MakeExportMesh on the same mesh). Errors: InvalidArgument for bad options, materials that do
// not validate, or a mesh whose weights do not match the B bases; CANCELLED when `cancel` fires
// (checked every 64 rows of charts).
absl::StatusOr<BakedTextures> BakeTextures(const BakeOptions& options, const AtlasMesh& atlas,
                                           const ExportMesh& export_mesh, const common::Mesh& mesh,
                                           const common::Materials& materials,
                                           const common::CancelToken& cancel);

// Writes a [0, 1] image to an 8-bit PNG storing the values as they are (no sRGB curve), for
// data textures (metallic-roughness, normal): common::WriteImage always sRGB-encodes PNG, so
// values are quantised to q/255 and pre-decoded with SrgbToLinear, which the encoder inverts
// exactly. ReadImage then returns SrgbToLinear(q/255); undo it with LinearToSrgb.
absl::Status WriteDataPng(const std::string& path, const common::FloatImage& values);

}  // namespace svbrdf::worker
