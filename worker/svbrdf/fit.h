// The two linear steps of the alternating optimisation (Nam et al. 2018, section 4):
//  - FitBases: the B basis BRDFs with weights and normals fixed. One non-negative least-squares
//    problem over the RGB albedos rho_b and the increments delta of each (grey) lobe table
//    (T_k = sum_{j >= k} delta_j), which makes every table non-negative and non-increasing by
//    construction; or one per colour channel when the lobes may be coloured.
//  - FitWeights: per vertex, least squares on the simplex (w >= 0, sum w = 1) with bases fixed.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "absl/status/statusor.h"
#include "common/brdf/brdf.h"
#include "worker/svbrdf/observations.h"

namespace svbrdf::worker {

// Per-vertex blending weights, V rows of B values.
using Weights = std::vector<std::vector<float>>;

struct BasisFitOptions {
  // Ridge added to the normal equations, relative to their largest diagonal entry; keeps bins
  // that no sample sees at zero instead of undetermined.
  double ridge = 1e-9;
  // Under a co-located flash a Lambertian term is indistinguishable from a lobe
  // T(theta_h) = (4 rho / pi) cos^2(theta_h): every photo samples the BRDF along theta_h only.
  // A small ridge on the table values (relative to the mean diagonal of the normal equations)
  // picks, among fits that explain the data equally, the one with the least lobe energy, i.e.
  // the largest albedo that keeps every table entry non-negative.
  double lobe_ridge = 1e-6;
  // The table is flat for theta_h below this (degrees): its increments there are pinned to 0.
  // Few samples reach theta_h ~ 0 and those that do sit on highlights, where a small weight error
  // of a shiny neighbour material can show as a spike; the relative rule below holds those off
  // broad lobes, and a sharp lobe (a lacquer's, half its light within 1 degree) needs the bins
  // near 0 (figures: docs/ACCURACY.md). Default 0.
  double lobe_flat_deg = 0;
  // And below this fraction of each lobe's own width (the theta_h below which half its mass
  // lies, measured on a first fit; alpha for GGX): a smooth lobe falls by < 5% there at 0.15,
  // while a broad weak lobe's first bins pick up its shiny neighbours' highlights. 0 = off.
  double lobe_flat_fraction = 0.15;
  // One lobe table per basis for all three channels (the albedo stays RGB): dielectrics
  // (glazes, paints, plastics) reflect white, and the channels' shared table separates it
  // better from a coloured albedo. Off for metals and other coloured highlights.
  bool grey_specular = true;
  // Where censored samples own the bins at the peak, raise them to the lobe that continues the
  // flanks (peaks.h) instead of the flat top at the clip that the least-energy rule leaves.
  bool continue_clipped_peaks = true;
  absl::Status Check() const;
};

// The photos' footprint on the mesh: a sample of vertex v is modelled as
// (1 - alpha) f(v) + alpha mean over v's neighbours j of f(j), f evaluated with j's normal and
// weights (and v's light and view directions). The blur DeblurWeights undoes, seen from the
// other side: with it the bases are fitted to what the photos saw, not to point values.
struct Footprint {
  const std::vector<std::vector<int>>* neighbours = nullptr;
  double alpha = 0;
};

// Samples and the state they are fitted under: `normals` and `weights` have one entry per vertex
// of `observations`; `ambient` is the room light L_a (observations.h).
struct VertexSamples {
  const Observations& observations;
  const std::vector<Eigen::Vector3d>& normals;
  const Weights& weights;
  Eigen::Vector3f ambient = Eigen::Vector3f::Zero();
};

// With `footprint` (alpha > 0) each sample's design row is blurred over its vertex's neighbours
// as above. With `fitted_ambient` the room light is fitted with the bases (samples.ambient is
// then ignored) and written there; without it, it is held at samples.ambient. Under a flash at
// the lens a uniform room light looks like extra albedo or a flat lobe; what tells it apart is
// the flash's distance (g = r^2 grows where the flash's light falls) and the samples beyond the
// lobe's theta_max. The bilinear rho_b * L_a is solved first with the light each basis reflects
// free (linear: NNLS), L_a taken from those, then the bases refitted with L_a held, L_a refitted
// to them in closed form, and the bases once more: fitting L_a after bases that had none would
// start in a valley where the bases have soaked it up.
absl::StatusOr<common::Materials> FitBases(const BasisFitOptions& options,
                                           const common::LobeModel& model, int num_bases,
                                           const VertexSamples& samples,
                                           const Footprint& footprint = {},
                                           Eigen::Vector3f* fitted_ambient = nullptr);

struct WeightFitOptions {
  int min_samples = 3;  // vertices with fewer samples keep their previous weights (holes)
  double ridge = 1e-9;  // relative ridge of the per-vertex problem
  // A prior toward the mean of the neighbours' weights, weighted by this fraction of the
  // vertex's own data (the mean diagonal of its normal equations): where its samples cannot tell
  // two bases apart (materials of one albedo, no sample near either's highlight) the neighbours
  // decide, where they can the samples do. `smoothing_sweeps` Jacobi sweeps, each from the
  // last's weights, carry it that many rings. 0 = off (and without FitWeights' `neighbours`);
  // the default, as at 0.02 (with censoring) `demo` lost 0.3 dB and its lobes 0.06
  // (docs/ACCURACY.md, "Parting materials of one albedo").
  double smoothness = 0;
  int smoothing_sweeps = 4;
  absl::Status Check() const;
};

struct WeightFitResult {
  Weights weights;
  std::vector<uint8_t> hole;  // 1 where a vertex had too few samples
  int holes = 0;
};

// `samples.weights` are the weights kept at holes (one row of B per vertex); `neighbours`
// (VertexNeighbours) the mesh's 1-rings for the smoothness prior.
absl::StatusOr<WeightFitResult> FitWeights(
    const WeightFitOptions& options, const common::Materials& materials,
    const VertexSamples& samples, const std::vector<std::vector<int>>* neighbours = nullptr);

// One deconvolution step for the blur of the photos (pixel area, bilinear lookup, JPEG's 2x2
// chroma): the weights fitted from point lookups are the true ones seen through that blur, which
// on the mesh is close to w -> (1 - alpha) w + alpha mean_neighbours(w). The Van Cittert step
// w + alpha (w - mean_neighbours(w)), projected back onto the simplex, undoes it to first order.
// alpha = 2 sigma^2 / d^2 for a blur of sigma pixels and neighbours d pixels apart. Holes (and
// their neighbours' contributions) are left alone; an empty `hole` means none. One step: iterated
// (projected Van Cittert) it gains little at weak blur and loses at the default photo_blur_px's
// (figures: docs/ACCURACY.md).
void DeblurWeights(const std::vector<std::vector<int>>& neighbours,
                   const std::vector<uint8_t>& hole, double alpha, Weights* weights);
// The same with a strength per vertex (`alpha` has one entry per vertex).
void DeblurWeights(const std::vector<std::vector<int>>& neighbours,
                   const std::vector<uint8_t>& hole, const std::vector<double>& alpha,
                   Weights* weights);

// `mesh` with its vertex properties replaced by the weights as w0..w{B-1} (the native model's
// and the renderer's layout).
common::Mesh MeshWithWeights(const common::Mesh& mesh, const Weights& weights);

// Root-mean-square error of the model over the samples without a clipped channel (all channels,
// each sample by its Observation::weight), in units of L'.
double ModelRmse(const common::Materials& materials, const Observations& observations,
                 const std::vector<Eigen::Vector3d>& normals, const Weights& weights,
                 const Eigen::Vector3f& ambient = Eigen::Vector3f::Zero());

}  // namespace svbrdf::worker
