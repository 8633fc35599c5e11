// Radiometrically normalised reflectance samples of every mesh vertex in every photo that sees it
// (docs/FORMATS.md, "Radiometry"). A sample stores L' = I * r_flash^2 / (s_k * kappa * falloff),
// the pixel value with exposure, flash intensity and inverse-square distance divided out, so that
// the model is L' = f(i, o; n) (n . i) + rho_d * L_a * g for whatever normal n the fit tries: the
// flash's light, and a uniform room light L_a (the ambient, per channel, in units of the flash's
// intensity) that the blended diffuse albedo rho_d reflects, scaled by the sample's
// g = r_flash^2 / falloff because the division by the flash's light applies to it too.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/brdf/brdf.h"
#include "common/camera/camera.h"
#include "common/image/float_image.h"
#include "common/mesh/mesh.h"
#include "common/progress/progress.h"
#include "common/render/render.h"

namespace svbrdf::worker {

struct Observation {
  uint32_t vertex = 0;
  uint32_t photo = 0;
  Eigen::Vector3f radiance = Eigen::Vector3f::Zero();    // L', linear RGB
  Eigen::Vector3f to_light = Eigen::Vector3f::UnitZ();   // unit, world frame, vertex -> flash
  Eigen::Vector3f to_viewer = Eigen::Vector3f::UnitZ();  // unit, world frame, vertex -> camera
  float ambient_gain = 0;  // g = r_flash^2 / falloff: L' of a white Lambertian under L_a = 1
  // Bit c set: channel c was clipped in the photo (a tap of its pixel at or above
  // ObservationOptions::saturation), so radiance[c] is only a lower bound of L'. The peaks of
  // shiny lobes are where photos clip; the fit uses these channels as one-sided (censored)
  // terms: a prediction above the bound costs nothing, one below it what it falls short.
  uint8_t censored = 0;
  bool Censored(int c) const { return (censored >> c) & 1; }
  // The sample's weight in every fit's least squares (SvbrdfOptions::highlight_level): 1, or
  // less for a highlight, whose residuals a pixel's misplacement makes large.
  float weight = 1;
  // How the surface normal changes across the pixel's footprint (ObservationOptions::
  // footprint_sigma_px) along the image's x and y, world frame; zero for a point sample. A photo's
  // pixel averages the surface it spans, and a sharp lobe changes within that (AnglesOver).
  Eigen::Vector3f normal_spread_x = Eigen::Vector3f::Zero();
  Eigen::Vector3f normal_spread_y = Eigen::Vector3f::Zero();
};

// The BRDF angles of a sample at the normals its pixel spans, with their shares (summing to 1):
// the normal alone for a point sample, else the normal and four sigma points normal +- sqrt(3)
// spread_x, +- sqrt(3) spread_y (normalised), a third and a sixth each: a lobe a degree wide is
// averaged over the few tenths of a degree that one pixel of a curved surface spans. Empty
// (count 0) when the sample is below the surface of `normal` itself.
struct FootprintAngles {
  int count = 0;
  std::array<common::BrdfAngles, 5> angles;
  std::array<double, 5> share{};
};
FootprintAngles AnglesOver(const Eigen::Vector3d& normal, const Observation& s);

// What a fit aims a sample's channel at: the measured value, or for a censored channel the
// larger of its bound and `predicted` (the current model's value). Refitting to these targets
// and updating them is a majorise-minimise descent of the censored least-squares cost.
inline double CensoredTarget(const Observation& s, int c, double predicted) {
  const double y = s.radiance[c];
  return s.Censored(c) && predicted > y ? predicted : y;
}
// The residual prediction - measurement, 0 for a censored channel predicted at or above its bound.
inline double CensoredResidual(const Observation& s, int c, double predicted) {
  return predicted - CensoredTarget(s, c, predicted);
}

// What became of the (vertex, photo) pairs a collection looked at, summed over the photos: the
// report says from them why a mesh got few samples.
struct SampleCounts {
  size_t in_frame = 0;     // the vertex in front of the camera and inside the frame
  size_t facing_away = 0;  // of those: facing away from the camera or the flash, or grazing
  size_t occluded = 0;     // hidden from the camera or the flash by the mesh
  size_t bad_pixel = 0;    // saturated (when not censored), or outside the flash's beam
  size_t kept = 0;
  size_t censored = 0;  // of the kept: with a clipped channel (Observation::censored)
};

// Samples grouped by vertex: samples of vertex v are [offsets[v], offsets[v+1]).
struct Observations {
  SampleCounts counts;
  std::vector<Observation> samples;
  std::vector<uint32_t> offsets;  // NumVertices() + 1 entries
  // The visibility pass: occlusion rays traced (vertex -> camera and vertex -> flash) and the
  // seconds they took (for its rays per second).
  size_t occlusion_rays = 0;
  double occlusion_seconds = 0;
  size_t NumVertices() const { return offsets.empty() ? 0 : offsets.size() - 1; }
  std::span<const Observation> OfVertex(size_t v) const {
    return {samples.data() + offsets[v], samples.data() + offsets[v + 1]};
  }
  // Rebuilds `offsets` after `samples` were sorted by vertex (or filtered).
  void Index(size_t num_vertices);
};

// One registered photo as the observation pass needs it.
struct PhotoView {
  std::string name;
  common::Camera camera;
  common::Rigid3d cam_from_world;
  double exposure_scale = 1;  // s_k = ExposureTime * ISO/100 / FNumber^2
  // The photo's encoding clips at white (8- and 16-bit integers); float photos (EXR, float TIFF,
  // a merged bracket) keep values above 1 as measured, so nothing in them is censored.
  bool clips = true;
};

struct ObservationOptions {
  // Samples whose view or light direction is closer than this to grazing (cosine with the
  // geometric normal) are dropped: they carry little signal and much error.
  double min_cos = 0.15;
  // A channel is clipped when a bilinear tap of it in the linear photo is >= this.
  double saturation = 0.98;
  // Keep clipped samples as censored ones (Observation::censored) instead of dropping them. Off
  // by default: on the `shiny` scene it lowered the fit to the unclipped pixels and the number of
  // bases chosen (figures: docs/ACCURACY.md, "Highlights").
  bool censor_saturated = false;
  // Pixels closer than this to the image border are dropped (bilinear lookups stay inside).
  int border_px = 2;
  // Sigma (pixels, [0, 3]) of what one sample integrates: the pixel's area (1/12 px^2 a side) and
  // the bilinear lookup (1/6) give 0.5. The model is averaged over the normals it spans
  // (Observation::normal_spread_x); 0 = point samples.
  double footprint_sigma_px = 0.5;
  absl::Status Check() const;  // names the bad field
};

// Loads photo `index` (of the views given to CollectObservations) as linear RGB, pixels as the
// cameras describe them. Called once per photo, in order, so only one image is held at a time.
using PhotoLoader = std::function<absl::StatusOr<common::FloatImage>(size_t index)>;

// Registered photos and how to load each.
struct PhotoSet {
  std::span<const PhotoView> views;
  const PhotoLoader& load;
};

// Projects every vertex of `mesh` (with normals) into every view, keeps the samples that are in
// the frustum, front-facing to camera and flash, not grazing, not occluded on the way to the
// camera or the flash (Embree), and not saturated; returns them grouped by vertex.
absl::StatusOr<Observations> CollectObservations(const ObservationOptions& options,
                                                 const common::Mesh& mesh, const PhotoSet& photos,
                                                 const common::Flash& flash,
                                                 const common::Progress& progress,
                                                 const common::CancelToken& cancel);

// L' of world point `p` in one photo (`light` its flash): the bilinear pixel at p's projection with
// exposure, flash intensity, falloff and inverse-square distance divided out; nullopt when p is
// behind the camera, within border_px of the image's edge or outside the beam, and when a
// channel is clipped unless `censored` is given: it then gets the clipped channels' bits.
std::optional<Eigen::Vector3f> NormalisedRadiance(
    const ObservationOptions& options, const common::FloatImage& image, const PhotoView& view,
    const common::PointLight& light, const Eigen::Vector3d& p, uint8_t* censored = nullptr);

// The samples as they would be with the flash at `to` instead of `from` (moved in the camera
// frame): to_light, ambient_gain and the inverse-square and falloff factors of L' recomputed.
// Visibility is not (a move of a centimetre or two changes only shadow edges): for the flash
// calibration's search, after which the samples are collected again.
Observations WithFlash(const Observations& observations, const common::Mesh& mesh,
                       std::span<const PhotoView> views, const common::Flash& from,
                       const common::Flash& to);

// The room light a basis of diffuse albedo rho reflects into a sample: rho * ambient * g.
common::Rgb AmbientTerm(const common::BasisBrdf& basis, const Eigen::Vector3f& ambient,
                        const Observation& sample);

// Column b of `rows` (3 x B): what basis b alone (weight 1) predicts for the sample at `normal`,
// room light included. False when the sample is below that normal's surface.
bool BasisRows(const common::Materials& materials, const Eigen::Vector3d& normal,
               const Observation& sample, const Eigen::Vector3f& ambient, Eigen::MatrixXd* rows);

// The model's prediction of a sample: sum_b w_b (f_b(i, o; n) (n . i) + AmbientTerm(b)); the
// flash's part is zero when (n, i, o) is degenerate (below the surface). `ambient` is L_a (zero:
// no room light).
common::Rgb PredictSample(const common::Materials& materials, std::span<const float> weights,
                          const Eigen::Vector3d& normal, const Observation& sample,
                          const Eigen::Vector3f& ambient = Eigen::Vector3f::Zero());

}  // namespace svbrdf::worker
