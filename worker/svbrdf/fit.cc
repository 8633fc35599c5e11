#include "worker/svbrdf/fit.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <functional>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "common/status/status_macros.h"
#include "worker/svbrdf/solvers.h"

namespace svbrdf::worker {
namespace {

// Sums over vertices run over kChunks fixed chunks, added in chunk order.
constexpr size_t kChunks = 16;  // FitBases holds one dim x dim matrix per chunk
size_t ChunkBegin(size_t n, size_t chunk) { return n * chunk / kChunks; }

absl::Status CheckSizes(const Observations& obs, const std::vector<Eigen::Vector3d>& normals,
                        const Weights& weights, int num_bases) {
  if (normals.size() != obs.NumVertices() || weights.size() != obs.NumVertices()) {
    return absl::InvalidArgumentError(
        absl::StrCat("observations cover ", obs.NumVertices(), " vertices but there are ",
                     normals.size(), " normals and ", weights.size(), " weight rows"));
  }
  for (const auto& w : weights) {
    if (static_cast<int>(w.size()) != num_bases) {
      return absl::InvalidArgumentError(
          absl::StrCat("a weight row has ", w.size(), " entries, expected ", num_bases));
    }
  }
  return absl::OkStatus();
}

// A lobe's width: the theta_h (radians) below which half of its mass lies, the mass being
// the integral of T cos(theta) sin(theta) dtheta (how an NDF is normalised) of the channel-mean
// table; alpha for GGX, 0.83 alpha for Beckmann. Unlike the half maximum it barely moves when a
// few samples put a spike into the first bins. 0 for an empty lobe.
double LobeWidth(const common::BasisBrdf& basis, const common::LobeModel& model) {
  const int n = model.num_bins;
  std::vector<double> cumulative(n, 0.0);
  for (int k = 1; k < n; ++k) {
    const double t0 = model.BinTheta(k - 1), t1 = model.BinTheta(k), mid = (t0 + t1) / 2;
    const double value = (basis.specular[k - 1].mean() + basis.specular[k].mean()) / 2;
    cumulative[k] = cumulative[k - 1] + value * std::cos(mid) * std::sin(mid) * (t1 - t0);
  }
  const double half = cumulative[n - 1] / 2;
  if (!(half > 0)) return 0;
  int k = 1;
  while (cumulative[k] < half) ++k;
  const double t = (half - cumulative[k - 1]) / (cumulative[k] - cumulative[k - 1]);
  return model.BinTheta(k - 1) + t * (model.BinTheta(k) - model.BinTheta(k - 1));
}

// The bases' normal equations in table form: unknowns z = [rho_0..rho_{B-1}, T_0[0..N-1], ...,
// T_{B-1}[0..N-1]]. The rows are the same for the three channels; only the right-hand sides
// differ.
struct NormalEquations {
  Eigen::MatrixXd q;
  Eigen::Matrix<double, Eigen::Dynamic, 3> c;
};

// Every sample's design row (blurred over its vertex's neighbours with a footprint), summed into
// the normal equations. Each row has <= 3B non-zeros, so they are accumulated in table form and
// changed to increments after. Fixed chunks of vertices are summed in chunk order: the sums do
// not depend on how the threads were scheduled, so two runs on the same input give the same fit
// (the stopping rule compares near-equal RMSEs, where rounding differences used to change the
// number of alternations).
NormalEquations AccumulateTableRows(const common::LobeModel& model, int num_bases,
                                    const VertexSamples& samples, const Footprint& footprint) {
  const int n = model.num_bins, nb = num_bases, dim = nb * (1 + n);
  const Observations& observations = samples.observations;
  const size_t nv = observations.NumVertices();
  const bool blurred = footprint.alpha > 0 && footprint.neighbours != nullptr;
  const NormalEquations zero{Eigen::MatrixXd::Zero(dim, dim),
                             Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(dim, 3)};
  std::vector<NormalEquations> partial(kChunks, zero);
  tbb::parallel_for(size_t{0}, kChunks, [&](size_t chunk) {
    NormalEquations& acc = partial[chunk];
    // One design row, dense with a list of its non-zeros (footprint rows touch a few bins of
    // several vertices; duplicates are summed).
    Eigen::VectorXd row = Eigen::VectorXd::Zero(dim);
    std::vector<int> idx;
    const auto add = [&](int i, double value) {
      if (value == 0) return;  // values are >= 0, so row[i] == 0 means "not listed yet"
      if (row[i] == 0) idx.push_back(i);
      row[i] += value;
    };
    // Adds `scale` x the row of a sample with vertex u's normal and weights.
    const auto add_vertex = [&](size_t u, const Observation& s, double scale) {
      const auto a = common::MakeBrdfAngles(samples.normals[u], s.to_light.cast<double>(),
                                            s.to_viewer.cast<double>());
      if (!a) return false;
      const double spec =
          common::Shadowing(model, *a) * common::FresnelRatio(model, a->cos_d) / (4 * a->cos_o);
      const bool in_table = a->theta_h <= model.theta_max_rad;
      const double x = model.BinCoordinate(a->theta_h);
      const int k = std::min(static_cast<int>(x), n - 2);
      const double t = std::clamp(x - k, 0.0, 1.0);
      for (int b = 0; b < nb; ++b) {
        const double w = scale * samples.weights[u][b];
        if (w <= 0) continue;
        add(b, w * a->cos_i / std::numbers::pi);
        if (in_table) {
          add(nb + b * n + k, w * spec * (1 - t));
          add(nb + b * n + k + 1, w * spec * t);
        }
      }
      return true;
    };
    for (size_t v = ChunkBegin(nv, chunk); v < ChunkBegin(nv, chunk + 1); ++v) {
      const std::vector<int>* around = blurred ? &(*footprint.neighbours)[v] : nullptr;
      const double own = around != nullptr && !around->empty() ? 1 - footprint.alpha : 1.0;
      for (const Observation& s : observations.OfVertex(v)) {
        const bool seen = add_vertex(v, s, own);
        if (seen && own < 1) {
          for (int j : *around) add_vertex(j, s, footprint.alpha / around->size());
        }
        if (seen) {
          for (int p : idx) {
            for (int r : idx) acc.q(p, r) += row[p] * row[r];
            for (int ch = 0; ch < 3; ++ch) acc.c(p, ch) += row[p] * s.radiance[ch];
          }
        }
        for (int i : idx) row[i] = 0;
        idx.clear();
      }
    }
  });
  NormalEquations total = zero;
  for (const NormalEquations& a : partial) {
    total.q += a.q;
    total.c += a.c;
  }
  return total;
}

// The system in the unknowns u = [rho, delta] that NonNegativeQp solves, z = m u.
struct IncrementSystem {
  int nb = 0, n = 0;  // bases, bins
  int nrho = 0;       // albedo unknowns: 3B when grey (one per channel), else B
  int channels = 0;   // right-hand sides: 1 when grey, else 3
  double mean_diag = 0;
  Eigen::MatrixXd m, qu, cu;
};

// Grey: one table per basis shared by the channels, unknowns [rho_0 (B), rho_1, rho_2, T]; the
// channels' rows are the same, so the joint normal equations are blocks of the per-channel ones.
// Else each channel is its own problem over [rho (B), T]. Then the lobe ridge, and the change to
// increments: T_k = sum_{j >= k} delta_j (upper-triangular ones per basis), which makes every
// table non-negative and non-increasing.
IncrementSystem ToIncrements(const BasisFitOptions& options, int n, int nb,
                             const NormalEquations& total) {
  IncrementSystem sys;
  sys.nb = nb;
  sys.n = n;
  const int nrho = options.grey_specular ? 3 * nb : nb, nt = nb * n, dimu = nrho + nt;
  sys.nrho = nrho;
  sys.channels = options.grey_specular ? 1 : 3;
  Eigen::MatrixXd q, c;
  if (options.grey_specular) {
    q = Eigen::MatrixXd::Zero(dimu, dimu);
    c = Eigen::MatrixXd::Zero(dimu, 1);
    for (int ch = 0; ch < 3; ++ch) {
      q.block(ch * nb, ch * nb, nb, nb) = total.q.topLeftCorner(nb, nb);
      q.block(ch * nb, nrho, nb, nt) = total.q.topRightCorner(nb, nt);
      q.block(nrho, ch * nb, nt, nb) = total.q.bottomLeftCorner(nt, nb);
      c.block(ch * nb, 0, nb, 1) = total.c.block(0, ch, nb, 1);
    }
    q.bottomRightCorner(nt, nt) = 3 * total.q.bottomRightCorner(nt, nt);
    c.bottomRows(nt) = total.c.bottomRows(nt).rowwise().sum();
  } else {
    q = total.q;
    c = total.c;
  }
  sys.mean_diag = std::max(1e-300, q.diagonal().mean());
  for (int i = nrho; i < dimu; ++i) q(i, i) += options.lobe_ridge * sys.mean_diag;
  // The lobe ends at 0 in its last bin (T is 0 beyond theta_max): delta_{N-1} is decoupled with
  // no right-hand side, so NNLS never frees it and the table reaches 0 continuously.
  sys.m = Eigen::MatrixXd::Zero(dimu, dimu);
  for (int i = 0; i < nrho; ++i) sys.m(i, i) = 1;
  for (int b = 0; b < nb; ++b) {
    for (int k = 0; k < n; ++k) {
      for (int j = k; j < n; ++j) sys.m(nrho + b * n + k, nrho + b * n + j) = 1;
    }
  }
  sys.qu = sys.m.transpose() * q * sys.m;
  sys.cu = sys.m.transpose() * c;
  sys.qu.diagonal().array() += options.ridge * std::max(1e-300, sys.qu.diagonal().maxCoeff());
  return sys;
}

// Solves with each basis' table flat below flat_rad[b]: pinned increments are the last one (the
// lobe ends at 0) and those inside the flat top (delta_k = T_k - T_{k+1} with
// theta_{k+1} <= flat).
absl::StatusOr<common::Materials> SolveFlatTopped(const BasisFitOptions& options,
                                                  const common::LobeModel& model,
                                                  const IncrementSystem& sys,
                                                  const std::vector<double>& flat_rad) {
  const int n = sys.n, nb = sys.nb, nrho = sys.nrho;
  Eigen::MatrixXd qp = sys.qu;
  Eigen::MatrixXd cp = sys.cu;
  for (int b = 0; b < nb; ++b) {
    std::vector<int> pinned = {n - 1};
    for (int k = 0; k + 1 < n && model.BinTheta(k + 1) <= flat_rad[b]; ++k) pinned.push_back(k);
    for (int k : pinned) {
      const int i = nrho + b * n + k;
      qp.row(i).setZero();
      qp.col(i).setZero();
      qp(i, i) = sys.mean_diag;
      cp.row(i).setZero();
    }
  }
  common::Materials materials;
  materials.model = model;
  materials.bases.assign(nb, common::BasisBrdf{});
  for (auto& basis : materials.bases) basis.specular.assign(n, common::Rgb::Zero());
  for (int col = 0; col < sys.channels; ++col) {
    SVBRDF_ASSIGN_OR_RETURN(const QpResult r, NonNegativeQp(qp, cp.col(col)));
    const Eigen::VectorXd z = sys.m * r.x;
    for (int ch = 0; ch < 3; ++ch) {
      if (!options.grey_specular && ch != col) continue;
      const int rho = options.grey_specular ? ch * nb : 0;
      for (int b = 0; b < nb; ++b) {
        // Albedo is physically at most 1; a larger fit means the flash scale is off, which the
        // caller handles (albedo is known up to kappa), so clamp only for the format's contract.
        materials.bases[b].diffuse[ch] = std::min(1.0, z[rho + b]);
        for (int k = 0; k < n; ++k) materials.bases[b].specular[k][ch] = z[nrho + b * n + k];
      }
    }
  }
  return materials;
}

}  // namespace

absl::Status BasisFitOptions::Check() const {
  if (!(ridge >= 0)) return absl::InvalidArgumentError("ridge must be >= 0");
  if (!(lobe_ridge >= 0)) return absl::InvalidArgumentError("lobe_ridge must be >= 0");
  if (!(lobe_flat_deg >= 0 && lobe_flat_deg < 30)) {
    return absl::InvalidArgumentError("lobe_flat_deg must be in [0, 30)");
  }
  if (!(lobe_flat_fraction >= 0 && lobe_flat_fraction < 1)) {
    return absl::InvalidArgumentError("lobe_flat_fraction must be in [0, 1)");
  }
  return absl::OkStatus();
}

absl::Status WeightFitOptions::Check() const {
  if (min_samples < 1) return absl::InvalidArgumentError("min_samples must be >= 1");
  if (!(ridge >= 0)) return absl::InvalidArgumentError("ridge must be >= 0");
  return absl::OkStatus();
}

absl::StatusOr<common::Materials> FitBases(const BasisFitOptions& options,
                                           const common::LobeModel& model, int num_bases,
                                           const VertexSamples& samples,
                                           const Footprint& footprint) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  SVBRDF_RETURN_IF_ERROR(model.Validate());
  const bool blurred = footprint.alpha > 0 && footprint.neighbours != nullptr;
  if (blurred && footprint.neighbours->size() != samples.normals.size()) {
    return absl::InvalidArgumentError("footprint neighbours: one list per vertex is needed");
  }
  if (num_bases < 1) return absl::InvalidArgumentError("num_bases must be >= 1");
  SVBRDF_RETURN_IF_ERROR(
      CheckSizes(samples.observations, samples.normals, samples.weights, num_bases));
  const NormalEquations table =
      AccumulateTableRows(model, num_bases, samples, blurred ? footprint : Footprint{});
  const IncrementSystem system = ToIncrements(options, model.num_bins, num_bases, table);
  const double floor_rad = options.lobe_flat_deg * std::numbers::pi / 180;
  std::vector<double> flat_rad(num_bases, floor_rad);
  SVBRDF_ASSIGN_OR_RETURN(common::Materials materials,
                          SolveFlatTopped(options, model, system, flat_rad));
  if (options.lobe_flat_fraction > 0) {
    // Then each table is flat below lobe_flat_fraction of its own width.
    bool changed = false;
    for (int b = 0; b < num_bases; ++b) {
      const double width = LobeWidth(materials.bases[b], model);
      flat_rad[b] = std::max(floor_rad, options.lobe_flat_fraction * width);
      changed = changed || flat_rad[b] > floor_rad;
    }
    if (changed) {
      SVBRDF_ASSIGN_OR_RETURN(materials, SolveFlatTopped(options, model, system, flat_rad));
    }
  }
  return materials;
}

absl::StatusOr<WeightFitResult> FitWeights(const WeightFitOptions& options,
                                           const common::Materials& materials,
                                           const Observations& observations,
                                           const std::vector<Eigen::Vector3d>& normals,
                                           const Weights& initial) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  const int nb = static_cast<int>(materials.bases.size());
  SVBRDF_RETURN_IF_ERROR(CheckSizes(observations, normals, initial, nb));
  const size_t nv = observations.NumVertices();
  WeightFitResult result;
  result.weights = initial;
  result.hole.assign(nv, 0);
  std::atomic<int> failures{0};
  tbb::parallel_for(size_t{0}, nv, [&](size_t v) {
    const auto samples = observations.OfVertex(v);
    Eigen::MatrixXd q = Eigen::MatrixXd::Zero(nb, nb);
    Eigen::VectorXd c = Eigen::VectorXd::Zero(nb);
    int used = 0;
    Eigen::MatrixXd row(3, nb);
    for (const Observation& s : samples) {
      const auto a =
          common::MakeBrdfAngles(normals[v], s.to_light.cast<double>(), s.to_viewer.cast<double>());
      if (!a) continue;
      for (int b = 0; b < nb; ++b) {
        row.col(b) =
            (common::EvalBasis(materials.bases[b], materials.model, *a) * a->cos_i).matrix();
      }
      q += row.transpose() * row;
      c += row.transpose() * s.radiance.cast<double>();
      ++used;
    }
    if (used < options.min_samples) {
      result.hole[v] = 1;
      return;
    }
    auto r = SimplexQp(q, c, options.ridge);
    if (!r.ok()) {
      ++failures;
      result.hole[v] = 1;
      return;
    }
    for (int b = 0; b < nb; ++b) result.weights[v][b] = static_cast<float>(r->x[b]);
  });
  for (uint8_t h : result.hole) result.holes += h;
  if (failures > 0 && static_cast<size_t>(failures) == nv) {
    return absl::InternalError("the weight fit failed at every vertex");
  }
  return result;
}

double ModelRmse(const common::Materials& materials, const Observations& observations,
                 const std::vector<Eigen::Vector3d>& normals, const Weights& weights) {
  const size_t nv = observations.NumVertices();
  // Per chunk, summed in order (deterministic, as in FitBases).
  std::vector<double> sums(kChunks, 0.0);
  std::vector<size_t> counts(kChunks, 0);
  tbb::parallel_for(size_t{0}, kChunks, [&](size_t chunk) {
    for (size_t v = ChunkBegin(nv, chunk); v < ChunkBegin(nv, chunk + 1); ++v) {
      for (const Observation& s : observations.OfVertex(v)) {
        const common::Rgb p = PredictSample(materials, weights[v], normals[v], s);
        sums[chunk] += (p - s.radiance.cast<double>().array()).square().sum();
        counts[chunk] += 3;
      }
    }
  });
  double sum = 0;
  size_t count = 0;
  for (size_t chunk = 0; chunk < kChunks; ++chunk) {
    sum += sums[chunk];
    count += counts[chunk];
  }
  return count ? std::sqrt(sum / count) : 0.0;
}

namespace {

// Euclidean projection of x onto the simplex {w >= 0, sum w = 1} (sort and threshold).
void ProjectOntoSimplex(Eigen::VectorXd* x) {
  Eigen::VectorXd sorted = *x;
  std::sort(sorted.data(), sorted.data() + sorted.size(), std::greater<double>());
  double running = 0, threshold = 0;
  for (int k = 0; k < sorted.size(); ++k) {
    running += sorted[k];
    const double candidate = (running - 1) / (k + 1);
    if (sorted[k] - candidate > 0) threshold = candidate;
  }
  *x = (x->array() - threshold).max(0.0);
}

}  // namespace

void DeblurWeights(const std::vector<std::vector<int>>& neighbours,
                   const std::vector<uint8_t>& hole, double alpha, Weights* weights) {
  if (!(alpha > 0)) return;
  DeblurWeights(neighbours, hole, std::vector<double>(weights->size(), alpha), weights);
}

void DeblurWeights(const std::vector<std::vector<int>>& neighbours,
                   const std::vector<uint8_t>& hole, const std::vector<double>& alpha,
                   Weights* weights) {
  if (weights->empty()) return;
  const size_t nb = (*weights)[0].size();
  const Weights blurred = *weights;
  const auto is_hole = [&](size_t v) { return !hole.empty() && hole[v]; };
  tbb::parallel_for(size_t{0}, blurred.size(), [&](size_t v) {
    if (is_hole(v) || !(alpha[v] > 0)) return;
    Eigen::VectorXd mean = Eigen::VectorXd::Zero(nb);
    int count = 0;
    for (int j : neighbours[v]) {
      if (is_hole(j)) continue;
      for (size_t b = 0; b < nb; ++b) mean[b] += blurred[j][b];
      ++count;
    }
    if (count == 0) return;
    mean /= count;
    Eigen::VectorXd target(nb);
    for (size_t b = 0; b < nb; ++b)
      target[b] = blurred[v][b] + alpha[v] * (blurred[v][b] - mean[b]);
    ProjectOntoSimplex(&target);
    for (size_t b = 0; b < nb; ++b) (*weights)[v][b] = static_cast<float>(target[b]);
  });
}

common::Mesh MeshWithWeights(const common::Mesh& mesh, const Weights& weights) {
  common::Mesh out = mesh;
  out.vertex_properties.clear();
  const size_t num_bases = weights.empty() ? 0 : weights[0].size();
  for (size_t b = 0; b < num_bases; ++b) {
    common::VertexProperty w{absl::StrCat("w", b), std::vector<float>(out.NumVertices())};
    for (size_t v = 0; v < out.NumVertices(); ++v) w.values[v] = weights[v][b];
    out.vertex_properties.push_back(std::move(w));
  }
  return out;
}

}  // namespace svbrdf::worker
