#include "worker/export/bake.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "common/formats/native_model.h"
#include "common/image/float_image.h"
#include "common/image/image_io.h"

namespace svbrdf::worker {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

// Residual sum of squares and best scale of the GGX fit at `alpha`.
double GgxResidual(const std::vector<double>& theta, const std::vector<double>& t, double alpha,
                   double* scale) {
  double td = 0, dd = 0;
  std::vector<double> d(theta.size());
  for (size_t k = 0; k < theta.size(); ++k) {
    d[k] = common::AnalyticNdf(common::AnalyticLobe::kGgx, alpha, theta[k]);
    td += t[k] * d[k];
    dd += d[k] * d[k];
  }
  const double s = dd > 0 ? std::max(0.0, td / dd) : 0.0;
  double r = 0;
  for (size_t k = 0; k < theta.size(); ++k) r += (t[k] - s * d[k]) * (t[k] - s * d[k]);
  *scale = s;
  return r;
}

// Closest point of triangle abc to p (Ericson, Real-Time Collision Detection 5.1.5), as
// barycentric coordinates.
Vector3d ClosestBarycentric(const Vector2d& p, const Vector2d& a, const Vector2d& b,
                            const Vector2d& c) {
  const Vector2d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
  const Vector2d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return {1 - v, v, 0};
  }
  const Vector2d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return {1 - w, 0, w};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - w, w};
  }
  const double denom = 1.0 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return {1 - v - w, v, w};
}

Vector3d AnyPerpendicular(const Vector3d& n) {
  const Vector3d helper = std::abs(n.x()) < 0.9 ? Vector3d::UnitX() : Vector3d::UnitY();
  return (helper - n * n.dot(helper)).normalized();
}

// What the texels of a bake are shaded from; all of it outlives the bake.
struct BakeInputs {
  const AtlasMesh& atlas;
  const ExportMesh& export_mesh;
  const common::Mesh& mesh;
  const common::Materials& materials;
  const std::vector<std::vector<float>>& weights;  // per basis, per source vertex
  const std::vector<double>& basis_roughness;      // per basis, sqrt of its GGX alpha
  bool has_shading;                                // the mesh carries shading normals
};

// Fails, naming what is wrong, when the inputs of BakeTextures do not fit together.
absl::Status CheckBakeInputs(const BakeOptions& options, const AtlasMesh& atlas,
                             const ExportMesh& export_mesh, const common::Mesh& mesh,
                             const common::Materials& materials) {
  if (absl::Status s = options.Check(); !s.ok()) return s;
  if (absl::Status s = materials.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("bake: materials: ", s.message()));
  }
  const int num_bases = static_cast<int>(materials.bases.size());
  if (num_bases < 1) return absl::InvalidArgumentError("bake: materials have no bases");
  for (int b = 0; b < num_bases && num_bases > 1; ++b) {
    if (mesh.FindProperty(absl::StrCat("w", b)) == nullptr) {
      return absl::InvalidArgumentError(
          absl::StrCat("bake: the mesh has no weight property w", b, " for ", num_bases, " bases"));
    }
  }
  if (export_mesh.positions.size() != atlas.uv.size()) {
    return absl::InvalidArgumentError("bake: export mesh and atlas differ in vertex count");
  }
  return absl::OkStatus();
}

// Writes texel (x, y) of the three maps from triangle t at barycentric coordinates `bary`.
void ShadeTexel(const BakeInputs& in, int t, const Vector3d& bary, int x, int y,
                BakedTextures* out) {
  const int num_bases = static_cast<int>(in.materials.bases.size());
  const Eigen::Vector3i& tri = in.atlas.triangles[t];
  common::Rgb albedo = common::Rgb::Zero();
  double roughness = 0, wsum = 0;
  Vector3d ng = Vector3d::Zero(), tg = Vector3d::Zero(), ns = Vector3d::Zero();
  for (int k = 0; k < 3; ++k) {
    const int v = tri[k], src = in.atlas.source_vertex[v];
    for (int b = 0; b < num_bases; ++b) {
      const double w = bary[k] * std::max(0.f, in.weights[b][src]);
      albedo += w * in.materials.bases[b].diffuse;
      roughness += w * in.basis_roughness[b];
      wsum += w;
    }
    ng += bary[k] * in.export_mesh.normals[v].cast<double>();
    tg += bary[k] * in.export_mesh.tangents[v].head<3>().cast<double>();
    ns += bary[k] *
          (in.has_shading ? in.mesh.normals[src] : in.export_mesh.normals[v].cast<double>());
  }
  if (wsum > 0) {
    albedo /= wsum;
    roughness /= wsum;
  }
  // The tangent frame as a viewer rebuilds it.
  const Vector3d nn = ng.norm() > 0 ? ng.normalized() : Vector3d::UnitZ();
  Vector3d tt = tg - nn * nn.dot(tg);
  tt = tt.norm() > 1e-12 ? tt.normalized() : AnyPerpendicular(nn);
  const double handedness = in.export_mesh.tangents[tri[0]].w();
  const Vector3d bb = nn.cross(tt) * handedness;
  Vector3d ts(ns.dot(tt), ns.dot(bb), ns.dot(nn));
  ts = ts.norm() > 0 ? ts.normalized() : Vector3d::UnitZ();
  for (int c = 0; c < 3; ++c) {
    out->base_color.at(x, y, c) = static_cast<float>(std::clamp(albedo[c], 0.0, 1.0));
    out->normal.at(x, y, c) = static_cast<float>(std::clamp(0.5 * ts[c] + 0.5, 0.0, 1.0));
  }
  out->metallic_roughness.at(x, y, 0) = 0.f;
  out->metallic_roughness.at(x, y, 1) = static_cast<float>(std::clamp(roughness, 0.0, 1.0));
  out->metallic_roughness.at(x, y, 2) = 0.f;  // metallic
}

// Two passes over the triangles: texel centres inside, then texels touched. `filled` is per
// texel 0 empty, 1 inside, 0.5 touched.
absl::Status RasterizeTriangles(const BakeInputs& in, const common::CancelToken& cancel,
                                std::vector<float>* filled, BakedTextures* out) {
  const AtlasMesh& atlas = in.atlas;
  const int n = atlas.size_px;
  const int num_tris = static_cast<int>(atlas.triangles.size());
  for (int pass = 0; pass < 2; ++pass) {
    for (int t = 0; t < num_tris; ++t) {
      if (t % 4096 == 0) {
        if (absl::Status s = cancel.Check("export: texture baking"); !s.ok()) return s;
      }
      const Eigen::Vector3i& tri = atlas.triangles[t];
      const Vector2d a = atlas.uv[tri[0]] * n, b = atlas.uv[tri[1]] * n, c = atlas.uv[tri[2]] * n;
      const Vector2d lo = a.cwiseMin(b).cwiseMin(c), hi = a.cwiseMax(b).cwiseMax(c);
      const int x0 = std::max(0, static_cast<int>(std::floor(lo.x() - 1)));
      const int y0 = std::max(0, static_cast<int>(std::floor(lo.y() - 1)));
      const int x1 = std::min(n - 1, static_cast<int>(std::floor(hi.x() + 1)));
      const int y1 = std::min(n - 1, static_cast<int>(std::floor(hi.y() + 1)));
      const double det = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
      for (int y = y0; y <= y1; ++y) {
        for (int x = x0; x <= x1; ++x) {
          float& f = (*filled)[static_cast<size_t>(y) * n + x];
          if (f == 1.f || (pass == 1 && f > 0)) continue;
          const Vector2d p(x + 0.5, y + 0.5);
          Vector3d bary;
          if (pass == 0) {
            if (std::abs(det) < 1e-20) continue;
            const double l1 = ((p - a).x() * (c - a).y() - (p - a).y() * (c - a).x()) / det;
            const double l2 = ((b - a).x() * (p - a).y() - (b - a).y() * (p - a).x()) / det;
            bary = Vector3d(1 - l1 - l2, l1, l2);
            if (bary.minCoeff() < -1e-9) continue;
          } else {
            bary = ClosestBarycentric(p, a, b, c);
            const Vector2d q = bary[0] * a + bary[1] * b + bary[2] * c;
            if ((q - p).cwiseAbs().maxCoeff() > 0.75) continue;
          }
          ShadeTexel(in, t, bary.cwiseMax(0.0) / bary.cwiseMax(0.0).sum(), x, y, out);
          f = pass == 0 ? 1.f : 0.5f;
        }
      }
    }
  }
  return absl::OkStatus();
}

// Dilation: each round fills empty texels next to filled ones with their neighbours' mean.
absl::Status DilateTextures(int rounds, const common::CancelToken& cancel,
                            std::vector<float>* filled_texels, BakedTextures* out) {
  std::vector<float>& filled = *filled_texels;
  const int n = out->base_color.width;
  for (int round = 0; round < rounds; ++round) {
    if (absl::Status s = cancel.Check("export: texture dilation"); !s.ok()) return s;
    std::vector<float> next = filled;
    for (int y = 0; y < n; ++y) {
      for (int x = 0; x < n; ++x) {
        if (filled[static_cast<size_t>(y) * n + x] > 0) continue;
        double acc[9] = {0};
        int count = 0;
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            const int xx = x + dx, yy = y + dy;
            if (xx < 0 || yy < 0 || xx >= n || yy >= n) continue;
            if (filled[static_cast<size_t>(yy) * n + xx] <= 0) continue;
            for (int c = 0; c < 3; ++c) {
              acc[c] += out->base_color.at(xx, yy, c);
              acc[3 + c] += out->metallic_roughness.at(xx, yy, c);
              acc[6 + c] += out->normal.at(xx, yy, c);
            }
            ++count;
          }
        }
        if (count == 0) continue;
        for (int c = 0; c < 3; ++c) {
          out->base_color.at(x, y, c) = static_cast<float>(acc[c] / count);
          out->metallic_roughness.at(x, y, c) = static_cast<float>(acc[3 + c] / count);
          out->normal.at(x, y, c) = static_cast<float>(acc[6 + c] / count);
        }
        next[static_cast<size_t>(y) * n + x] = 0.25f;
      }
    }
    filled.swap(next);
  }
  return absl::OkStatus();
}

// Texels no chart reaches: neutral values (black, fully rough, flat normal).
void FillUnreachedTexels(const std::vector<float>& filled, BakedTextures* out) {
  const int n = out->base_color.width;
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      if (filled[static_cast<size_t>(y) * n + x] > 0) continue;
      out->metallic_roughness.at(x, y, 1) = 1.f;
      out->normal.at(x, y, 0) = out->normal.at(x, y, 1) = 0.5f;
      out->normal.at(x, y, 2) = 1.f;
    }
  }
}

}  // namespace

GgxFit FitGgx(const common::BasisBrdf& basis, const common::LobeModel& model) {
  GgxFit fit;
  const int n = static_cast<int>(basis.specular.size());
  std::vector<double> theta, t;
  double tt = 0;
  for (int k = 0; k < n; ++k) {
    const double th = model.BinTheta(k);
    // D is 0 at grazing; the table may hold anything there.
    if (th >= std::numbers::pi / 2) continue;
    theta.push_back(th);
    t.push_back(common::Luminance(basis.specular[k]));
    tt += t.back() * t.back();
  }
  if (tt <= 0) {
    fit.empty = true;
    return fit;
  }
  // Log-spaced search, then golden section around the best grid point.
  constexpr int kGrid = 120;
  const double log_lo = std::log(kMinAlpha), log_hi = 0.0;
  double best_r = 1e300, best_x = 0, scale = 0;
  for (int i = 0; i <= kGrid; ++i) {
    const double x = log_lo + (log_hi - log_lo) * i / kGrid;
    const double r = GgxResidual(theta, t, std::exp(x), &scale);
    if (r < best_r) {
      best_r = r;
      best_x = x;
    }
  }
  const double step = (log_hi - log_lo) / kGrid;
  double a = std::max(log_lo, best_x - step), b = std::min(log_hi, best_x + step);
  const double phi = 0.5 * (std::sqrt(5.0) - 1);
  double x1 = b - phi * (b - a), x2 = a + phi * (b - a);
  double f1 = GgxResidual(theta, t, std::exp(x1), &scale);
  double f2 = GgxResidual(theta, t, std::exp(x2), &scale);
  for (int it = 0; it < 60; ++it) {
    if (f1 < f2) {
      b = x2;
      x2 = x1;
      f2 = f1;
      x1 = b - phi * (b - a);
      f1 = GgxResidual(theta, t, std::exp(x1), &scale);
    } else {
      a = x1;
      x1 = x2;
      f1 = f2;
      x2 = a + phi * (b - a);
      f2 = GgxResidual(theta, t, std::exp(x2), &scale);
    }
  }
  double x = 0.5 * (a + b);
  double r = GgxResidual(theta, t, std::exp(x), &scale);
  if (best_r < r) {  // the grid point was better (flat residual): keep it
    x = best_x;
    r = GgxResidual(theta, t, std::exp(x), &scale);
  }
  fit.alpha = std::exp(x);
  fit.scale = scale;
  fit.rms_rel = std::sqrt(r / tt);
  return fit;
}

ExportMesh MakeExportMesh(const AtlasMesh& atlas, const common::Mesh& mesh) {
  const std::vector<Vector3d> vertex_normals = common::ComputeVertexNormals(mesh);
  const size_t nv = atlas.uv.size();
  ExportMesh out;
  out.positions.resize(nv);
  out.normals.resize(nv);
  out.uvs.resize(nv);
  out.triangles = atlas.triangles;
  for (size_t v = 0; v < nv; ++v) {
    out.positions[v] = mesh.positions[atlas.source_vertex[v]].cast<float>();
    out.normals[v] = vertex_normals[atlas.source_vertex[v]].normalized().cast<float>();
    out.uvs[v] = atlas.uv[v].cast<float>();
  }
  // Per triangle the unit directions of dP/du and -dP/dv (see bake.h), summed per vertex with
  // the triangle's 3D area as weight.
  std::vector<Vector3d> tan(nv, Vector3d::Zero()), bit(nv, Vector3d::Zero());
  for (const Eigen::Vector3i& tri : atlas.triangles) {
    const Vector3d p0 = mesh.positions[atlas.source_vertex[tri[0]]];
    const Vector3d e1 = mesh.positions[atlas.source_vertex[tri[1]]] - p0;
    const Vector3d e2 = mesh.positions[atlas.source_vertex[tri[2]]] - p0;
    const Vector2d d1 = atlas.uv[tri[1]] - atlas.uv[tri[0]];
    const Vector2d d2 = atlas.uv[tri[2]] - atlas.uv[tri[0]];
    const double det = d1.x() * d2.y() - d1.y() * d2.x();
    if (std::abs(det) < 1e-30) continue;
    const Vector3d dp_du = (e1 * d2.y() - e2 * d1.y()) / det;
    const Vector3d dp_dv = (e2 * d1.x() - e1 * d2.x()) / det;
    const double area = 0.5 * e1.cross(e2).norm();
    if (!(dp_du.norm() > 0) || !(dp_dv.norm() > 0)) continue;
    for (int k = 0; k < 3; ++k) {
      tan[tri[k]] += area * dp_du.normalized();
      bit[tri[k]] -= area * dp_dv.normalized();
    }
  }
  out.tangents.resize(nv);
  for (size_t v = 0; v < nv; ++v) {
    const Vector3d n = out.normals[v].cast<double>();
    Vector3d t = tan[v] - n * n.dot(tan[v]);
    t = t.norm() > 1e-12 ? t.normalized() : AnyPerpendicular(n);
    const double w = n.cross(t).dot(bit[v]) < 0 ? -1.0 : 1.0;
    out.tangents[v] = Eigen::Vector4f(t.x(), t.y(), t.z(), w);
  }
  return out;
}

absl::Status BakeOptions::Check() const {
  if (dilation_px < 0 || dilation_px > 64) {
    return absl::InvalidArgumentError(
        absl::StrCat("bake.dilation_px must be in [0, 64], got ", dilation_px));
  }
  return absl::OkStatus();
}

absl::StatusOr<BakedTextures> BakeTextures(const BakeOptions& options, const AtlasMesh& atlas,
                                           const ExportMesh& export_mesh, const common::Mesh& mesh,
                                           const common::Materials& materials,
                                           const common::CancelToken& cancel) {
  if (absl::Status s = CheckBakeInputs(options, atlas, export_mesh, mesh, materials); !s.ok()) {
    return s;
  }
  const int num_bases = static_cast<int>(materials.bases.size());
  const std::vector<std::vector<float>> weights = common::MeshWeights(mesh, num_bases);
  const bool has_shading = mesh.normals.size() == mesh.NumVertices();

  BakedTextures out;
  std::vector<double> basis_roughness(num_bases);
  for (int b = 0; b < num_bases; ++b) {
    out.fits.push_back(FitGgx(materials.bases[b], materials.model));
    basis_roughness[b] = std::sqrt(std::clamp(out.fits.back().alpha, 0.0, 1.0));
  }

  const int n = atlas.size_px;
  out.base_color = common::FloatImage::Filled(n, n, 3, 0.f);
  out.metallic_roughness = common::FloatImage::Filled(n, n, 3, 0.f);
  out.normal = common::FloatImage::Filled(n, n, 3, 0.5f);
  std::vector<float> filled(static_cast<size_t>(n) * n, 0.f);  // 0 empty, 1 inside, 0.5 touched

  const BakeInputs in{atlas, export_mesh, mesh, materials, weights, basis_roughness, has_shading};
  if (absl::Status s = RasterizeTriangles(in, cancel, &filled, &out); !s.ok()) return s;
  size_t covered = 0;
  for (const float f : filled) covered += f > 0;
  out.filled_fraction = static_cast<double>(covered) / filled.size();

  if (absl::Status s = DilateTextures(options.dilation_px, cancel, &filled, &out); !s.ok()) {
    return s;
  }
  FillUnreachedTexels(filled, &out);
  return out;
}

absl::Status WriteDataPng(const std::string& path, const common::FloatImage& values) {
  common::FloatImage encoded = values;
  for (float& v : encoded.pixels) {
    const float q = std::round(std::clamp(v, 0.f, 1.f) * 255.f) / 255.f;
    v = common::SrgbToLinear(q);
  }
  return common::WriteImage(path, encoded);
}

}  // namespace svbrdf::worker
