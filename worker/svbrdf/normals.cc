#include "worker/svbrdf/normals.h"

#include <tbb/parallel_for.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "common/status/status_macros.h"

namespace svbrdf::worker {
namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;

// One vertex's least-squares problem in its normal: its samples and the two regularisers.
struct VertexProblem {
  const common::Materials& materials;
  std::span<const Observation> samples;
  std::span<const float> weights;
  const Eigen::Vector3f& ambient;
  const Eigen::Vector3d& geometric;
  Eigen::Vector3d neighbour_mean;
  double sqrt_geo = 0, sqrt_smooth = 0;
};

// Stacked residuals of one vertex for normal n: 3 per sample, 3 for each regulariser.
void Residuals(const VertexProblem& problem, const Eigen::Vector3d& n, Eigen::VectorXd* r) {
  const auto samples = problem.samples;
  r->resize(3 * samples.size() + 6);
  for (size_t k = 0; k < samples.size(); ++k) {
    const common::Rgb p =
        PredictSample(problem.materials, problem.weights, n, samples[k], problem.ambient);
    const double w = std::sqrt(samples[k].weight);
    for (int c = 0; c < 3; ++c) (*r)[3 * k + c] = w * CensoredResidual(samples[k], c, p[c]);
  }
  r->segment<3>(3 * samples.size()) = problem.sqrt_geo * (n - problem.geometric);
  r->segment<3>(3 * samples.size() + 3) = problem.sqrt_smooth * (n - problem.neighbour_mean);
}

}  // namespace

absl::Status NormalFitOptions::Check() const {
  if (!(geometric_weight >= 0)) return absl::InvalidArgumentError("geometric_weight must be >= 0");
  if (!(smoothness_weight >= 0))
    return absl::InvalidArgumentError("smoothness_weight must be >= 0");
  if (iterations < 1) return absl::InvalidArgumentError("iterations must be >= 1");
  if (min_samples < 1) return absl::InvalidArgumentError("min_samples must be >= 1");
  if (!(max_deviation_deg > 0 && max_deviation_deg <= 90)) {
    return absl::InvalidArgumentError("max_deviation_deg must be in (0, 90]");
  }
  return absl::OkStatus();
}

std::vector<std::vector<int>> VertexNeighbours(const common::Mesh& mesh) {
  std::vector<std::vector<int>> n(mesh.NumVertices());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int a = 0; a < 3; ++a) {
      n[t[a]].push_back(t[(a + 1) % 3]);
      n[t[a]].push_back(t[(a + 2) % 3]);
    }
  }
  for (auto& list : n) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  return n;
}

absl::StatusOr<NormalFitResult> FitNormals(const NormalFitOptions& options,
                                           const common::Materials& materials,
                                           const VertexSamples& samples_now,
                                           const common::Mesh& mesh,
                                           const std::vector<Eigen::Vector3d>& geometric) {
  const Observations& observations = samples_now.observations;
  const std::vector<Eigen::Vector3d>& current = samples_now.normals;
  const Weights& weights = samples_now.weights;
  SVBRDF_RETURN_IF_ERROR(options.Check());
  const size_t nv = mesh.NumVertices();
  if (observations.NumVertices() != nv || geometric.size() != nv || current.size() != nv ||
      weights.size() != nv) {
    return absl::InvalidArgumentError(absl::StrCat(
        "FitNormals: the mesh has ", nv, " vertices but there are ", observations.NumVertices(),
        " observation groups, ", geometric.size(), " geometric and ", current.size(),
        " current normals and ", weights.size(), " weight rows"));
  }
  const auto neighbours = VertexNeighbours(mesh);
  const double min_cos_dev = std::cos(options.max_deviation_deg / kDegPerRad);
  NormalFitResult result;
  result.normals = current;
  std::vector<uint8_t> hole(nv, 0);
  std::vector<double> change(nv, 0.0);
  tbb::parallel_for(size_t{0}, nv, [&](size_t v) {
    const auto samples = observations.OfVertex(v);
    if (static_cast<int>(samples.size()) < options.min_samples) {
      hole[v] = 1;
      return;
    }
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int j : neighbours[v]) mean += current[j];
    mean = mean.norm() > 1e-12 ? Eigen::Vector3d(mean.normalized()) : geometric[v];
    double data_scale = 0;
    for (const Observation& s : samples) {
      data_scale += s.weight * s.radiance.cast<double>().squaredNorm();
    }
    data_scale = std::max(data_scale, 1e-30);
    const VertexProblem problem{materials,
                                samples,
                                weights[v],
                                samples_now.ambient,
                                geometric[v],
                                mean,
                                std::sqrt(options.geometric_weight * data_scale),
                                std::sqrt(options.smoothness_weight * data_scale)};

    Eigen::Vector3d n = current[v].normalized();
    Eigen::VectorXd r, r_step;
    Residuals(problem, n, &r);
    double cost = r.squaredNorm();
    double lambda = 1e-3;
    for (int it = 0; it < options.iterations; ++it) {
      // Tangent-plane parametrisation n(a, b) = normalize(n + a t + b s).
      const Eigen::Vector3d t = n.unitOrthogonal(), s = n.cross(t);
      Eigen::MatrixXd jac(r.size(), 2);
      const double h = 1e-6;
      for (int d = 0; d < 2; ++d) {
        const Eigen::Vector3d nd = (n + h * (d == 0 ? t : s)).normalized();
        Residuals(problem, nd, &r_step);
        jac.col(d) = (r_step - r) / h;
      }
      Eigen::Matrix2d jtj = jac.transpose() * jac;
      const Eigen::Vector2d jtr = jac.transpose() * r;
      // Levenberg-Marquardt damping: accept a step only when it lowers the cost.
      bool improved = false;
      for (int tries = 0; tries < 6 && !improved; ++tries) {
        Eigen::Matrix2d damped = jtj;
        damped.diagonal() *= 1 + lambda;
        damped.diagonal().array() += 1e-12;
        const Eigen::Vector2d step = -damped.ldlt().solve(jtr);
        const Eigen::Vector3d candidate = (n + step[0] * t + step[1] * s).normalized();
        Residuals(problem, candidate, &r_step);
        const double c = r_step.squaredNorm();
        if (c < cost) {
          n = candidate;
          r = r_step;
          cost = c;
          lambda = std::max(lambda / 10, 1e-9);
          improved = true;
        } else {
          lambda *= 10;
        }
      }
      if (!improved) break;
    }
    if (n.dot(geometric[v]) < min_cos_dev) {
      hole[v] = 1;  // an implausible fit: keep the previous normal
      return;
    }
    change[v] = std::acos(std::clamp(n.dot(current[v].normalized()), -1.0, 1.0)) * kDegPerRad;
    result.normals[v] = n;
  });
  double sum = 0;
  for (size_t v = 0; v < nv; ++v) {
    result.holes += hole[v];
    sum += change[v];
  }
  result.mean_change_deg = nv ? sum / nv : 0;
  return result;
}

}  // namespace svbrdf::worker
