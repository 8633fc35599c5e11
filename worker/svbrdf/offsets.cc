#include "worker/svbrdf/offsets.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/stats/stats.h"
#include "common/status/status_macros.h"
#include "worker/svbrdf/solvers.h"

namespace svbrdf::worker {

absl::Status OffsetOptions::Check() const {
  if (!(range_px >= 0 && range_px <= 20)) {
    return absl::InvalidArgumentError(
        absl::StrCat("offset_range_px must be in [0, 20], got ", range_px));
  }
  if (range_px > 0 && !(step_px > 0 && step_px <= range_px)) {
    return absl::InvalidArgumentError(
        absl::StrCat("offset_step_px must be in (0, offset_range_px], got ", step_px));
  }
  if (!(smoothness >= 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("offset_smoothness must be >= 0, got ", smoothness));
  }
  if (smoothing_iterations < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("offset smoothing_iterations must be >= 0, got ", smoothing_iterations));
  }
  if (patch_rings < 0 || patch_rings > 5) {
    return absl::InvalidArgumentError(
        absl::StrCat("offset_patch_rings must be in [0, 5], got ", patch_rings));
  }
  if (!(significance >= 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("offset_significance must be >= 0, got ", significance));
  }
  if (min_samples < 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("offset min_samples must be >= 2, got ", min_samples));
  }
  return absl::OkStatus();
}

double ParabolaMinimum(double a, double b, double c) {
  const double curvature = a - 2 * b + c;
  if (!(curvature > 0)) return 0;
  return std::clamp(0.5 * (a - c) / curvature, -0.5, 0.5);
}

namespace {

// Per vertex: the normal matrix Q = sum A^T A of its samples (the design does not change with
// the offset: same directions, same bases) and, per candidate offset, c = A^T y and y.y.
struct CandidateSums {
  int nb = 0;              // bases
  int half = 0;            // candidates on each side of offset 0
  int num_candidates = 0;  // 2 half + 1
  double step = 0;         // metres between candidates
  size_t per_candidate = 0, stride = 0;
  std::vector<double> sums;  // stride values per vertex
  std::vector<int> used;     // samples per vertex valid at every candidate
  const double* Of(size_t v) const { return sums.data() + v * stride; }
};

absl::Status AccumulateCandidates(const ObservationOptions& lookup, const OffsetInputs& in,
                                  const common::Progress& progress,
                                  const common::CancelToken& cancel, CandidateSums* out) {
  CandidateSums& c = *out;
  const size_t nv = in.mesh.NumVertices();
  c.per_candidate = static_cast<size_t>(c.nb) + 1;
  c.stride = static_cast<size_t>(c.nb * c.nb) + c.num_candidates * c.per_candidate;
  c.sums.assign(nv * c.stride, 0.0);
  c.used.assign(nv, 0);
  // The samples of each photo (a vertex appears once per photo, so a photo's samples can be
  // accumulated in parallel).
  const std::span<const PhotoView> views = in.views;
  std::vector<std::vector<uint32_t>> by_photo(views.size());
  for (uint32_t i = 0; i < in.train.samples.size(); ++i) {
    const uint32_t k = in.train.samples[i].photo;
    if (k >= views.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat("offsets: a sample names photo ", k, " of ", views.size()));
    }
    by_photo[k].push_back(i);
  }
  const float inverse_scale = static_cast<float>(1 / in.radiance_scale);
  for (size_t k = 0; k < views.size(); ++k) {
    if (by_photo[k].empty()) continue;
    SVBRDF_RETURN_IF_ERROR(cancel.Check("offsets"));
    SVBRDF_ASSIGN_OR_RETURN(const common::FloatImage image, in.load(k));
    const common::PointLight light = common::FlashLight(in.flash, views[k].cam_from_world);
    tbb::parallel_for(size_t{0}, by_photo[k].size(), [&](size_t j) {
      const Observation& s = in.train.samples[by_photo[k][j]];
      const size_t v = s.vertex;
      std::vector<Eigen::Vector3f> y(c.num_candidates);
      for (int t = 0; t < c.num_candidates; ++t) {
        const Eigen::Vector3d p = in.mesh.positions[v] + ((t - c.half) * c.step) * in.geometric[v];
        const auto radiance = NormalisedRadiance(lookup, image, views[k], light, p);
        if (!radiance) return;  // a sample counts only where every candidate sees it
        y[t] = *radiance * inverse_scale;
      }
      Eigen::MatrixXd row(3, c.nb);
      if (!BasisRows(in.materials, in.normals[v], s, in.ambient, &row)) return;
      double* at = c.sums.data() + v * c.stride;
      Eigen::Map<Eigen::MatrixXd>(at, c.nb, c.nb) += row.transpose() * row;
      for (int t = 0; t < c.num_candidates; ++t) {
        double* ct = at + c.nb * c.nb + t * c.per_candidate;
        const Eigen::Vector3d yt = y[t].cast<double>();
        Eigen::Map<Eigen::VectorXd>(ct, c.nb) += row.transpose() * yt;
        ct[c.nb] += yt.squaredNorm();
      }
      ++c.used[v];
    });
    progress.Report(common::Stage::kSvbrdf, static_cast<double>(k + 1) / views.size(),
                    absl::StrCat("[", k + 1, "/", views.size(), "] ", views[k].name));
  }
  return absl::OkStatus();
}

// Per vertex and candidate: the residual with the weights re-fitted; `has_cost` marks the
// vertices with at least min_samples samples.
std::vector<double> CandidateCosts(const OffsetOptions& options, const CandidateSums& c,
                                   std::vector<char>* has_cost) {
  const size_t nv = c.used.size();
  std::vector<double> costs(nv * c.num_candidates, 0.0);
  has_cost->assign(nv, 0);
  tbb::parallel_for(size_t{0}, nv, [&](size_t v) {
    if (c.used[v] < options.min_samples) return;
    const double* in = c.Of(v);
    const Eigen::MatrixXd q = Eigen::Map<const Eigen::MatrixXd>(in, c.nb, c.nb);
    for (int t = 0; t < c.num_candidates; ++t) {
      const double* ct = in + c.nb * c.nb + t * c.per_candidate;
      const Eigen::VectorXd cv = Eigen::Map<const Eigen::VectorXd>(ct, c.nb);
      const auto w = SimplexQp(q, cv, 1e-9);
      if (!w.ok()) return;
      // |A w - y|^2 = y.y - 2 c.w + w.Q w = y.y + 2 * objective.
      costs[v * c.num_candidates + t] = ct[c.nb] + 2 * w->objective;
    }
    (*has_cost)[v] = 1;
  });
  return costs;
}

// The vertex and its neighbours up to `rings` edges away.
std::vector<int> Patch(const std::vector<std::vector<int>>& neighbours, size_t v, int rings) {
  std::vector<int> patch = {static_cast<int>(v)};
  size_t ring_begin = 0;
  for (int ring = 0; ring < rings; ++ring) {
    const size_t ring_end = patch.size();
    for (size_t i = ring_begin; i < ring_end; ++i) {
      for (int u : neighbours[patch[i]]) {
        if (std::find(patch.begin(), patch.end(), u) == patch.end()) patch.push_back(u);
      }
    }
    ring_begin = ring_end;
  }
  return patch;
}

struct PatchMeasurements {
  std::vector<double> measured, confidence;  // per vertex: metres, and 0 where not measured
  std::vector<char> significant;
};

// Per patch (the vertex and its neighbours up to patch_rings away): the summed residual curve,
// its minimum, how sharp that minimum is (the confidence), and whether the patch's photos
// say it is off at all. A patch on the surface still finds a minimum somewhere; with white
// noise of variance s2 per value the residual's drop from offset 0 to the best offset is
// about s2 times a chi-square of one degree of freedom, so a drop under `significance` times
// s2 is noise and the patch stays where it is.
PatchMeasurements MeasurePatches(const OffsetOptions& options,
                                 const std::vector<std::vector<int>>& neighbours,
                                 const CandidateSums& c, const std::vector<double>& costs,
                                 const std::vector<char>& has_cost) {
  const size_t nv = c.used.size();
  const int n = c.num_candidates;
  PatchMeasurements m;
  m.measured.assign(nv, 0.0);
  m.confidence.assign(nv, 0.0);
  m.significant.assign(nv, 0);
  tbb::parallel_for(size_t{0}, nv, [&](size_t v) {
    if (!has_cost[v]) return;
    std::vector<double> pooled(n, 0.0);
    double values = 0;
    int members = 0;
    for (int u : Patch(neighbours, v, options.patch_rings)) {
      if (!has_cost[u]) continue;
      for (int t = 0; t < n; ++t) pooled[t] += costs[u * n + t];
      values += 3.0 * c.used[u] - (c.nb - 1);  // three channels per sample, less the free weights
      ++members;
    }
    const int best =
        static_cast<int>(std::min_element(pooled.begin(), pooled.end()) - pooled.begin());
    if (best == 0 || best == n - 1) return;  // out of range: left to neighbours
    const double a = pooled[best - 1], b = pooled[best], cc = pooled[best + 1];
    m.confidence[v] = std::max(0.0, a - 2 * b + cc) / members;
    const double noise = b / std::max(1.0, values);
    if (pooled[c.half] - b > options.significance * noise) {
      m.significant[v] = 1;
      m.measured[v] = (best - c.half + ParabolaMinimum(a, b, cc)) * c.step;
    }
  });
  return m;
}

// The offset field: min sum_v conf_v (d_v - m_v)^2 + lambda sum_edges (d_u - d_v)^2 by Jacobi
// sweeps from the measurements, lambda relative to the median confidence; m_v is 0 where the
// patch's drop was not significant.
void SmoothOffsets(const OffsetOptions& options, const std::vector<std::vector<int>>& neighbours,
                   const PatchMeasurements& m, double metres_per_px, OffsetResult* result) {
  const size_t nv = m.measured.size();
  std::vector<double> confident;
  std::vector<double> abs_measured_px, signed_measured_px;
  for (size_t v = 0; v < nv; ++v) {
    if (m.confidence[v] > 0) confident.push_back(m.confidence[v]);
    if (m.significant[v]) {
      abs_measured_px.push_back(std::abs(m.measured[v]) / metres_per_px);
      signed_measured_px.push_back(m.measured[v] / metres_per_px);
    }
  }
  result->measured = static_cast<int>(confident.size());
  result->significant = static_cast<int>(abs_measured_px.size());
  if (confident.empty()) return;
  result->median_abs_measured_px = common::Median(abs_measured_px);
  result->median_measured_px = common::Median(signed_measured_px);
  const double lambda = options.smoothness * common::Median(confident);
  std::vector<double> field = m.measured, next(nv, 0.0);
  for (int it = 0; it < options.smoothing_iterations; ++it) {
    tbb::parallel_for(size_t{0}, nv, [&](size_t v) {
      double num = m.confidence[v] * m.measured[v], den = m.confidence[v];
      for (int u : neighbours[v]) {
        num += lambda * field[u];
        den += lambda;
      }
      next[v] = den > 0 ? num / den : 0.0;
    });
    field.swap(next);
  }
  std::vector<double> abs_px(nv);
  for (size_t v = 0; v < nv; ++v) abs_px[v] = std::abs(field[v]) / metres_per_px;
  result->median_abs_px = common::Median(abs_px);
  result->offsets = std::move(field);
}

}  // namespace

absl::StatusOr<OffsetResult> PhotometricOffsets(const OffsetOptions& options,
                                                const ObservationOptions& lookup,
                                                const OffsetInputs& inputs,
                                                const common::Progress& progress,
                                                const common::CancelToken& cancel) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  const size_t nv = inputs.mesh.NumVertices();
  if (inputs.train.NumVertices() != nv || inputs.normals.size() != nv ||
      inputs.neighbours.size() != nv) {
    return absl::InvalidArgumentError(absl::StrCat(
        "offsets: ", nv, " vertices but ", inputs.train.NumVertices(), " observed, ",
        inputs.normals.size(), " normals, ", inputs.neighbours.size(), " neighbour lists"));
  }
  OffsetResult result;
  result.offsets.assign(nv, 0.0);
  if (options.range_px <= 0 || !(inputs.metres_per_px > 0) || nv == 0) return result;
  CandidateSums sums;
  sums.nb = static_cast<int>(inputs.materials.bases.size());
  sums.half = static_cast<int>(std::floor(options.range_px / options.step_px + 1e-9));
  sums.num_candidates = 2 * sums.half + 1;
  sums.step = options.step_px * inputs.metres_per_px;
  SVBRDF_RETURN_IF_ERROR(AccumulateCandidates(lookup, inputs, progress, cancel, &sums));
  std::vector<char> has_cost;
  const std::vector<double> costs = CandidateCosts(options, sums, &has_cost);
  const PatchMeasurements measured =
      MeasurePatches(options, inputs.neighbours, sums, costs, has_cost);
  SmoothOffsets(options, inputs.neighbours, measured, inputs.metres_per_px, &result);
  progress.Report(
      common::Stage::kSvbrdf, 1.0,
      absl::StrFormat("%d of %zu vertices measured, %d off significantly: median offset %.2f px, "
                      "|offset| %.2f px (smoothed %.2f px)",
                      result.measured, nv, result.significant, result.median_measured_px,
                      result.median_abs_measured_px, result.median_abs_px));
  return result;
}

}  // namespace svbrdf::worker
