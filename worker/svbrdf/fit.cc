#include "worker/svbrdf/fit.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <functional>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "common/status/status_macros.h"
#include "worker/svbrdf/peaks.h"
#include "worker/svbrdf/solvers.h"

namespace svbrdf::worker {
namespace {

// Sums over vertices run over kChunks fixed chunks, added in chunk order.
constexpr size_t kChunks = 16;  // FitBases holds one dim x dim matrix per chunk
// A clipped core narrower than this many table bins (0.1 degrees with the default 90) is left.
constexpr int kMinClippedBins = 3;
// Active-set passes over the censored samples (each adds only theirs to the sums).
constexpr int kCensoredPasses = 3;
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
// differ. The room light adds g w_b L_a[ch] to the albedo entries of channel ch's rows; with
// a_b = g w_b (the light basis b reflects per unit albedo and room light), the sums p = sum a
// row^T, r = sum a a^T and d = sum a y give the equations for any L_a (HoldAmbient) or with the
// light each basis reflects as unknowns of its own (FreeAmbient).
struct NormalEquations {
  Eigen::MatrixXd q;
  Eigen::Matrix<double, Eigen::Dynamic, 3> c;
  Eigen::MatrixXd p, r;                        // B x dim, B x B
  Eigen::Matrix<double, Eigen::Dynamic, 3> d;  // B x 3
  NormalEquations& operator+=(const NormalEquations& o) {
    q += o.q;
    c += o.c;
    p += o.p;
    r += o.r;
    d += o.d;
    return *this;
  }
};

// The bases the censored samples are aimed by in an active-set pass of FitBases, and the room
// light they were fitted with.
struct CensoredAim {
  const common::Materials* materials = nullptr;
  Eigen::Vector3f ambient = Eigen::Vector3f::Zero();
};

// What the bases are fitted to for sample s of vertex v. Without `aim`: the samples with no
// clipped channel, at their radiance. With it, the censored ones only, as a squared hinge: a
// clipped channel that `aim` predicts below its bound is aimed at the bound, one at or above it at
// the prediction (no pull), the unclipped channels at their radiance; a sample clipped in every
// channel and predicted above its bounds is left out.
std::optional<Eigen::Vector3d> Targets(const VertexSamples& samples, size_t v, const Observation& s,
                                       const CensoredAim* aim) {
  Eigen::Vector3d y = s.radiance.cast<double>();
  if (aim == nullptr) return s.censored == 0 ? std::optional(y) : std::nullopt;
  if (s.censored == 0) return std::nullopt;
  const common::Rgb p =
      PredictSample(*aim->materials, samples.weights[v], samples.normals[v], s, aim->ambient);
  bool active = false;
  for (int c = 0; c < 3; ++c) {
    if (!s.Censored(c)) continue;
    if (p[c] < y[c]) {
      active = true;
    } else {
      y[c] = p[c];
    }
  }
  if (!active && s.censored == 0b111) return std::nullopt;
  return y;
}

// Every sample's design row (blurred over its vertex's neighbours with a footprint), summed into
// the normal equations. Each row has <= 3B non-zeros, so they are accumulated in table form and
// changed to increments after. Fixed chunks of vertices are summed in chunk order: the sums do
// not depend on how the threads were scheduled, so two runs on the same input give the same fit
// (the stopping rule compares near-equal RMSEs, where rounding differences used to change the
// number of alternations).
NormalEquations AccumulateTableRows(const common::LobeModel& model, int num_bases,
                                    const VertexSamples& samples, const Footprint& footprint,
                                    const CensoredAim* aim) {
  const int n = model.num_bins, nb = num_bases, dim = nb * (1 + n);
  const Observations& observations = samples.observations;
  const size_t nv = observations.NumVertices();
  const bool blurred = footprint.alpha > 0 && footprint.neighbours != nullptr;
  const NormalEquations zero{Eigen::MatrixXd::Zero(dim, dim),
                             Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(dim, 3),
                             Eigen::MatrixXd::Zero(nb, dim), Eigen::MatrixXd::Zero(nb, nb),
                             Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(nb, 3)};
  std::vector<NormalEquations> partial(kChunks, zero);
  tbb::parallel_for(size_t{0}, kChunks, [&](size_t chunk) {
    NormalEquations& acc = partial[chunk];
    // One design row, dense with a list of its non-zeros (footprint rows touch a few bins of
    // several vertices; duplicates are summed), and its room-light part a.
    Eigen::VectorXd row = Eigen::VectorXd::Zero(dim);
    Eigen::VectorXd room = Eigen::VectorXd::Zero(nb);
    std::vector<int> idx;
    const auto add = [&](int i, double value) {
      if (value == 0) return;  // values are >= 0, so row[i] == 0 means "not listed yet"
      if (row[i] == 0) idx.push_back(i);
      row[i] += value;
    };
    // Adds `scale` x the row of a sample with vertex u's normal and weights.
    const auto add_vertex = [&](size_t u, const Observation& s, double scale) {
      const FootprintAngles over = AnglesOver(samples.normals[u], s);
      for (int i = 0; i < over.count; ++i) {
        const common::BrdfAngles& a = over.angles[i];
        const double spec =
            common::Shadowing(model, a) * common::FresnelRatio(model, a.cos_d) / (4 * a.cos_o);
        const bool in_table = a.theta_h <= model.theta_max_rad;
        const double x = model.BinCoordinate(a.theta_h);
        const int k = std::min(static_cast<int>(x), n - 2);
        const double t = std::clamp(x - k, 0.0, 1.0);
        for (int b = 0; b < nb; ++b) {
          const double w = scale * over.share[i] * samples.weights[u][b];
          if (w <= 0) continue;
          add(b, w * a.cos_i / std::numbers::pi);
          room[b] += w * s.ambient_gain;
          if (in_table) {
            add(nb + b * n + k, w * spec * (1 - t));
            add(nb + b * n + k + 1, w * spec * t);
          }
        }
      }
      return over.count > 0;
    };
    for (size_t v = ChunkBegin(nv, chunk); v < ChunkBegin(nv, chunk + 1); ++v) {
      const std::vector<int>* around = blurred ? &(*footprint.neighbours)[v] : nullptr;
      const double own = around != nullptr && !around->empty() ? 1 - footprint.alpha : 1.0;
      for (const Observation& s : observations.OfVertex(v)) {
        const std::optional<Eigen::Vector3d> target = Targets(samples, v, s, aim);
        if (!target) continue;
        const Eigen::Vector3d& y = *target;
        const bool seen = add_vertex(v, s, own);
        if (seen && own < 1) {
          for (int j : *around) add_vertex(j, s, footprint.alpha / around->size());
        }
        if (seen) {
          const double w = s.weight;
          for (int p : idx) {
            for (int r : idx) acc.q(p, r) += w * row[p] * row[r];
            for (int ch = 0; ch < 3; ++ch) acc.c(p, ch) += w * row[p] * y[ch];
            for (int b = 0; b < nb; ++b) acc.p(b, p) += w * room[b] * row[p];
          }
          acc.r += w * room * room.transpose();
          acc.d += w * room * y.transpose();
        }
        for (int i : idx) row[i] = 0;
        idx.clear();
        room.setZero();
      }
    }
  });
  NormalEquations total = zero;
  for (const NormalEquations& a : partial) total += a;
  return total;
}

// Per-channel normal equations over [albedo-like unknowns (na per basis set), T]: na = B with the
// room light held, 2B with the light each basis reflects free.
struct ChannelEquations {
  int na = 0;
  std::array<Eigen::MatrixXd, 3> q;
  Eigen::Matrix<double, Eigen::Dynamic, 3> c;
};

// Channel ch's rows with the room light at ambient[ch]: q + l (E p + p^T E^T) + l^2 E r E^T,
// E putting the B albedo entries first.
ChannelEquations HoldAmbient(const NormalEquations& t, int nb, const Eigen::Vector3d& ambient) {
  ChannelEquations e;
  e.na = nb;
  e.c = t.c;
  for (int ch = 0; ch < 3; ++ch) {
    const double l = ambient[ch];
    e.q[ch] = t.q;
    if (l == 0) continue;
    e.q[ch].topRows(nb) += l * t.p;
    e.q[ch].leftCols(nb) += l * t.p.transpose();
    e.q[ch].topLeftCorner(nb, nb) += l * l * t.r;
    e.c.col(ch).head(nb) += l * t.d.col(ch);
  }
  return e;
}

// Unknowns [rho (B), alpha (B), T]: alpha_b = rho_b L_a, the room light basis b reflects, free.
ChannelEquations FreeAmbient(const NormalEquations& t, int nb) {
  const int dim = static_cast<int>(t.q.rows()), nt = dim - nb;
  ChannelEquations e;
  e.na = 2 * nb;
  Eigen::MatrixXd q = Eigen::MatrixXd::Zero(dim + nb, dim + nb);
  q.topLeftCorner(nb, nb) = t.q.topLeftCorner(nb, nb);
  q.block(0, 2 * nb, nb, nt) = t.q.topRightCorner(nb, nt);
  q.block(2 * nb, 0, nt, nb) = t.q.bottomLeftCorner(nt, nb);
  q.bottomRightCorner(nt, nt) = t.q.bottomRightCorner(nt, nt);
  q.block(nb, 0, nb, nb) = t.p.leftCols(nb);
  q.block(0, nb, nb, nb) = t.p.leftCols(nb).transpose();
  q.block(nb, nb, nb, nb) = t.r;
  q.block(nb, 2 * nb, nb, nt) = t.p.rightCols(nt);
  q.block(2 * nb, nb, nt, nb) = t.p.rightCols(nt).transpose();
  e.q = {q, q, q};
  e.c.setZero(dim + nb, 3);
  e.c.topRows(nb) = t.c.topRows(nb);
  e.c.middleRows(nb, nb) = t.d;
  e.c.bottomRows(nt) = t.c.bottomRows(nt);
  return e;
}

// The system in the unknowns u = [rho, delta] that NonNegativeQp solves, z = m u; one per
// right-hand side.
struct IncrementSystem {
  int nb = 0, n = 0;  // bases, bins
  int na = 0;         // albedo-like unknowns per channel (ChannelEquations::na)
  int nrho = 0;       // albedo-like unknowns in all: 3 na when grey (one set per channel), else na
  int channels = 0;   // right-hand sides: 1 when grey, else 3
  Eigen::MatrixXd m;
  std::vector<double> mean_diag;
  std::vector<Eigen::MatrixXd> qu;
  Eigen::MatrixXd cu;
};

// Grey: one table per basis shared by the channels, unknowns [a_0 (na), a_1, a_2, T]; the
// channels' table rows are the same, so the joint normal equations are blocks of the per-channel
// ones. Else each channel is its own problem over [a (na), T]. Then the lobe ridge, and the
// change to increments: T_k = sum_{j >= k} delta_j (upper-triangular ones per basis), which
// makes every table non-negative and non-increasing.
IncrementSystem ToIncrements(const BasisFitOptions& options, int n, int nb,
                             const ChannelEquations& total) {
  IncrementSystem sys;
  sys.nb = nb;
  sys.n = n;
  const int na = total.na, nt = nb * n;
  const int nrho = options.grey_specular ? 3 * na : na, dimu = nrho + nt;
  sys.na = na;
  sys.nrho = nrho;
  sys.channels = options.grey_specular ? 1 : 3;
  std::vector<Eigen::MatrixXd> qs;
  Eigen::MatrixXd c;
  if (options.grey_specular) {
    Eigen::MatrixXd q = Eigen::MatrixXd::Zero(dimu, dimu);
    c = Eigen::MatrixXd::Zero(dimu, 1);
    for (int ch = 0; ch < 3; ++ch) {
      const Eigen::MatrixXd& qc = total.q[ch];
      q.block(ch * na, ch * na, na, na) = qc.topLeftCorner(na, na);
      q.block(ch * na, nrho, na, nt) = qc.topRightCorner(na, nt);
      q.block(nrho, ch * na, nt, na) = qc.bottomLeftCorner(nt, na);
      q.bottomRightCorner(nt, nt) += qc.bottomRightCorner(nt, nt);
      c.block(ch * na, 0, na, 1) = total.c.block(0, ch, na, 1);
      c.bottomRows(nt) += total.c.block(na, ch, nt, 1);
    }
    qs.push_back(std::move(q));
  } else {
    qs.assign(total.q.begin(), total.q.end());
    c = total.c;
  }
  // The lobe ends at 0 in its last bin (T is 0 beyond theta_max): delta_{N-1} is decoupled with
  // no right-hand side, so NNLS never frees it and the table reaches 0 continuously.
  sys.m = Eigen::MatrixXd::Zero(dimu, dimu);
  for (int i = 0; i < nrho; ++i) sys.m(i, i) = 1;
  for (int b = 0; b < nb; ++b) {
    for (int k = 0; k < n; ++k) {
      for (int j = k; j < n; ++j) sys.m(nrho + b * n + k, nrho + b * n + j) = 1;
    }
  }
  for (Eigen::MatrixXd& q : qs) {
    const double mean_diag = std::max(1e-300, q.diagonal().mean());
    for (int i = nrho; i < dimu; ++i) q(i, i) += options.lobe_ridge * mean_diag;
    Eigen::MatrixXd qu = sys.m.transpose() * q * sys.m;
    qu.diagonal().array() += options.ridge * std::max(1e-300, qu.diagonal().maxCoeff());
    sys.mean_diag.push_back(mean_diag);
    sys.qu.push_back(std::move(qu));
  }
  sys.cu = sys.m.transpose() * c;
  return sys;
}

// Bases, and with the light each basis reflects free (na = 2B), that light per basis.
struct BasesSolution {
  common::Materials materials;
  std::vector<common::Rgb> reflected;  // alpha_b, empty with the room light held
};

// Solves with each basis' table flat below flat_rad[b]: pinned increments are the last one (the
// lobe ends at 0) and those inside the flat top (delta_k = T_k - T_{k+1} with
// theta_{k+1} <= flat).
absl::StatusOr<BasesSolution> SolveFlatTopped(const BasisFitOptions& options,
                                              const common::LobeModel& model,
                                              const IncrementSystem& sys,
                                              const std::vector<double>& flat_rad) {
  const int n = sys.n, nb = sys.nb, nrho = sys.nrho;
  const bool free_ambient = sys.na > nb;
  BasesSolution out;
  common::Materials& materials = out.materials;
  materials.model = model;
  materials.bases.assign(nb, common::BasisBrdf{});
  for (auto& basis : materials.bases) basis.specular.assign(n, common::Rgb::Zero());
  if (free_ambient) out.reflected.assign(nb, common::Rgb::Zero());
  for (int col = 0; col < sys.channels; ++col) {
    Eigen::MatrixXd qp = sys.qu[col];
    Eigen::VectorXd cp = sys.cu.col(col);
    for (int b = 0; b < nb; ++b) {
      std::vector<int> pinned = {n - 1};
      for (int k = 0; k + 1 < n && model.BinTheta(k + 1) <= flat_rad[b]; ++k) pinned.push_back(k);
      for (int k : pinned) {
        const int i = nrho + b * n + k;
        qp.row(i).setZero();
        qp.col(i).setZero();
        qp(i, i) = sys.mean_diag[col];
        cp[i] = 0;
      }
    }
    SVBRDF_ASSIGN_OR_RETURN(const QpResult r, NonNegativeQp(qp, cp));
    const Eigen::VectorXd z = sys.m * r.x;
    for (int ch = 0; ch < 3; ++ch) {
      if (!options.grey_specular && ch != col) continue;
      const int rho = options.grey_specular ? ch * sys.na : 0;
      for (int b = 0; b < nb; ++b) {
        // Albedo is physically at most 1; a larger fit means the flash scale is off, which the
        // caller handles (albedo is known up to kappa), so clamp only for the format's contract.
        materials.bases[b].diffuse[ch] = std::min(1.0, z[rho + b]);
        if (free_ambient) out.reflected[b][ch] = z[rho + nb + b];
        for (int k = 0; k < n; ++k) materials.bases[b].specular[k][ch] = z[nrho + b * n + k];
      }
    }
  }
  return out;
}

// The bases from `equations`: flat below lobe_flat_deg, then below lobe_flat_fraction of each
// lobe's own width.
absl::StatusOr<BasesSolution> SolveBases(const BasisFitOptions& options,
                                         const common::LobeModel& model, int num_bases,
                                         const ChannelEquations& equations) {
  const IncrementSystem system = ToIncrements(options, model.num_bins, num_bases, equations);
  const double floor_rad = options.lobe_flat_deg * std::numbers::pi / 180;
  std::vector<double> flat_rad(num_bases, floor_rad);
  SVBRDF_ASSIGN_OR_RETURN(BasesSolution solution,
                          SolveFlatTopped(options, model, system, flat_rad));
  if (options.lobe_flat_fraction > 0) {
    bool changed = false;
    for (int b = 0; b < num_bases; ++b) {
      const double width = LobeWidth(solution.materials.bases[b], model);
      flat_rad[b] = std::max(floor_rad, options.lobe_flat_fraction * width);
      changed = changed || flat_rad[b] > floor_rad;
    }
    if (changed) {
      SVBRDF_ASSIGN_OR_RETURN(solution, SolveFlatTopped(options, model, system, flat_rad));
    }
  }
  return solution;
}

// L_a from the light each basis reflects: per channel, sum_b r_bb alpha_b rho_b / sum_b r_bb
// rho_b^2 (each basis counted by its samples' room-light mass), >= 0.
Eigen::Vector3d AmbientFromReflected(const NormalEquations& t, const BasesSolution& free) {
  Eigen::Vector3d ambient = Eigen::Vector3d::Zero();
  for (int ch = 0; ch < 3; ++ch) {
    double num = 0, den = 0;
    for (size_t b = 0; b < free.reflected.size(); ++b) {
      const double rho = free.materials.bases[b].diffuse[ch];
      num += t.r(b, b) * free.reflected[b][ch] * rho;
      den += t.r(b, b) * rho * rho;
    }
    ambient[ch] = den > 0 ? std::max(0.0, num / den) : 0.0;
  }
  return ambient;
}

// L_a that fits the samples best with the bases held (least squares per channel, >= 0), from the
// sums alone: with a_ch = sum_b rho_b[ch] a_b and z_ch the bases' table-form unknowns,
// L_a[ch] = rho^T (d - p z_ch) / rho^T r rho.
Eigen::Vector3d AmbientGivenBases(const NormalEquations& t, const common::Materials& materials) {
  const int nb = static_cast<int>(materials.bases.size()), n = materials.model.num_bins;
  Eigen::Vector3d ambient = Eigen::Vector3d::Zero();
  for (int ch = 0; ch < 3; ++ch) {
    Eigen::VectorXd z(nb * (1 + n)), rho(nb);
    for (int b = 0; b < nb; ++b) {
      rho[b] = z[b] = materials.bases[b].diffuse[ch];
      for (int k = 0; k < n; ++k) z[nb + b * n + k] = materials.bases[b].specular[k][ch];
    }
    const double den = rho.dot(t.r * rho);
    if (den > 0) ambient[ch] = std::max(0.0, rho.dot(t.d.col(ch) - t.p * z) / den);
  }
  return ambient;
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

namespace {

// One vertex's weight problem: min 0.5 w^T q w - c^T w.
struct WeightEquations {
  Eigen::MatrixXd q;
  Eigen::VectorXd c;
};

// The normal equations of vertex v's samples; empty when fewer than `min_samples` are usable.
WeightEquations VertexWeightEquations(const common::Materials& materials,
                                      const VertexSamples& samples, size_t v, int min_samples) {
  const int nb = static_cast<int>(materials.bases.size());
  WeightEquations e{Eigen::MatrixXd::Zero(nb, nb), Eigen::VectorXd::Zero(nb)};
  int used = 0;
  Eigen::MatrixXd row(3, nb);
  for (const Observation& s : samples.observations.OfVertex(v)) {
    if (!BasisRows(materials, samples.normals[v], s, samples.ambient, &row)) continue;
    e.q += s.weight * row.transpose() * row;
    Eigen::Vector3d y = s.radiance.cast<double>();
    if (s.censored != 0) {
      // Aimed by the new bases with the weights they replace (CensoredTarget).
      const Eigen::Vector3d p =
          row * Eigen::Map<const Eigen::VectorXf>(samples.weights[v].data(), nb).cast<double>();
      for (int ch = 0; ch < 3; ++ch) y[ch] = CensoredTarget(s, ch, p[ch]);
    }
    e.c += s.weight * row.transpose() * y;
    ++used;
  }
  if (used < min_samples) return {};
  return e;
}

// Adds WeightFitOptions::smoothness's prior toward the mean of v's neighbours' `weights` (holes
// left out) to v's equations.
void AddNeighbourPrior(const std::vector<std::vector<int>>& neighbours,
                       const std::vector<uint8_t>& hole, const Weights& weights, size_t v,
                       const WeightFitOptions& options, WeightEquations* e) {
  const int nb = static_cast<int>(e->c.size());
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(nb);
  int count = 0;
  for (int j : neighbours[v]) {
    if (hole[j]) continue;
    mean += Eigen::Map<const Eigen::VectorXf>(weights[j].data(), nb).cast<double>();
    ++count;
  }
  if (count == 0) return;
  const double lambda = options.smoothness * e->q.trace() / nb;
  e->q.diagonal().array() += lambda;
  e->c += lambda * mean / count;
}

}  // namespace

absl::Status WeightFitOptions::Check() const {
  if (min_samples < 1) return absl::InvalidArgumentError("min_samples must be >= 1");
  if (!(ridge >= 0)) return absl::InvalidArgumentError("ridge must be >= 0");
  if (!(smoothness >= 0)) return absl::InvalidArgumentError("smoothness must be >= 0");
  if (smoothing_sweeps < 0 || smoothing_sweeps > 50) {
    return absl::InvalidArgumentError("smoothing_sweeps must be in 0..50");
  }
  return absl::OkStatus();
}

absl::StatusOr<common::Materials> FitBases(const BasisFitOptions& options,
                                           const common::LobeModel& model, int num_bases,
                                           const VertexSamples& samples, const Footprint& footprint,
                                           Eigen::Vector3f* fitted_ambient) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  SVBRDF_RETURN_IF_ERROR(model.Validate());
  const bool blurred = footprint.alpha > 0 && footprint.neighbours != nullptr;
  if (blurred && footprint.neighbours->size() != samples.normals.size()) {
    return absl::InvalidArgumentError("footprint neighbours: one list per vertex is needed");
  }
  if (num_bases < 1) return absl::InvalidArgumentError("num_bases must be >= 1");
  SVBRDF_RETURN_IF_ERROR(
      CheckSizes(samples.observations, samples.normals, samples.weights, num_bases));
  const Footprint used = blurred ? footprint : Footprint{};
  // The samples without a clipped channel; the censored ones are added by active set below.
  const NormalEquations exact = AccumulateTableRows(model, num_bases, samples, used, nullptr);
  Eigen::Vector3d ambient = samples.ambient.cast<double>();
  const auto solve = [&](const NormalEquations& table) -> absl::StatusOr<common::Materials> {
    if (fitted_ambient == nullptr) {
      SVBRDF_ASSIGN_OR_RETURN(
          BasesSolution held,
          SolveBases(options, model, num_bases, HoldAmbient(table, num_bases, ambient)));
      return std::move(held.materials);
    }
    SVBRDF_ASSIGN_OR_RETURN(const BasesSolution free,
                            SolveBases(options, model, num_bases, FreeAmbient(table, num_bases)));
    ambient = AmbientFromReflected(table, free);
    common::Materials materials;
    for (int pass = 0; pass < 2; ++pass) {
      SVBRDF_ASSIGN_OR_RETURN(
          BasesSolution held,
          SolveBases(options, model, num_bases, HoldAmbient(table, num_bases, ambient)));
      materials = std::move(held.materials);
      if (pass == 0) ambient = AmbientGivenBases(table, materials);
    }
    return materials;
  };
  SVBRDF_ASSIGN_OR_RETURN(common::Materials materials, solve(exact));
  const auto& all = samples.observations.samples;
  const bool censored =
      std::any_of(all.begin(), all.end(), [](const Observation& s) { return s.censored != 0; });
  // Squared hinges by active set: each pass aims the censored samples by the last solution's
  // bases (never by a continued peak, which would feed on itself).
  for (int pass = 0; censored && pass < kCensoredPasses; ++pass) {
    const CensoredAim aim{&materials, ambient.cast<float>()};
    NormalEquations total = AccumulateTableRows(model, num_bases, samples, used, &aim);
    total += exact;
    SVBRDF_ASSIGN_OR_RETURN(materials, solve(total));
  }
  if (fitted_ambient != nullptr) *fitted_ambient = ambient.cast<float>();
  if (censored && options.continue_clipped_peaks) {
    ContinueClippedPeaks(MassPerBin(model, num_bases, samples), kMinClippedBins, &materials);
  }
  return materials;
}

absl::StatusOr<WeightFitResult> FitWeights(const WeightFitOptions& options,
                                           const common::Materials& materials,
                                           const VertexSamples& samples,
                                           const std::vector<std::vector<int>>* neighbours) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  const int nb = static_cast<int>(materials.bases.size());
  SVBRDF_RETURN_IF_ERROR(CheckSizes(samples.observations, samples.normals, samples.weights, nb));
  const size_t nv = samples.observations.NumVertices();
  if (neighbours != nullptr && neighbours->size() != nv) {
    return absl::InvalidArgumentError("FitWeights: one list of neighbours per vertex needed");
  }
  WeightFitResult result;
  result.weights = samples.weights;
  result.hole.assign(nv, 0);
  std::vector<uint8_t> failed(nv, 0);
  const auto solve = [&](size_t v, const WeightEquations& e) {
    auto r = SimplexQp(e.q, e.c, options.ridge);
    failed[v] = !r.ok();
    if (!r.ok()) return;
    for (int b = 0; b < nb; ++b) result.weights[v][b] = static_cast<float>(r->x[b]);
  };
  const bool smooth = neighbours != nullptr && options.smoothness > 0;
  // Each vertex's normal equations (empty at a hole), kept for the smoothing sweeps only.
  std::vector<WeightEquations> equations(smooth ? nv : 0);
  tbb::parallel_for(size_t{0}, nv, [&](size_t v) {
    WeightEquations e = VertexWeightEquations(materials, samples, v, options.min_samples);
    result.hole[v] = e.q.size() == 0;
    if (result.hole[v]) return;
    solve(v, e);
    if (smooth) equations[v] = std::move(e);
  });
  for (int sweep = 1; smooth && sweep <= options.smoothing_sweeps; ++sweep) {
    const Weights previous = result.weights;
    tbb::parallel_for(size_t{0}, nv, [&](size_t v) {
      if (result.hole[v]) return;
      WeightEquations e = equations[v];
      AddNeighbourPrior(*neighbours, result.hole, previous, v, options, &e);
      solve(v, e);
    });
  }
  // A vertex whose last sweep failed keeps its weights from before and is a hole.
  size_t failures = 0;
  for (size_t v = 0; v < nv; ++v) {
    failures += failed[v];
    result.hole[v] |= failed[v];
    result.holes += result.hole[v];
  }
  if (failures > 0 && failures == nv) {
    return absl::InternalError("the weight fit failed at every vertex");
  }
  return result;
}

double ModelRmse(const common::Materials& materials, const Observations& observations,
                 const std::vector<Eigen::Vector3d>& normals, const Weights& weights,
                 const Eigen::Vector3f& ambient) {
  const size_t nv = observations.NumVertices();
  // Per chunk, summed in order (deterministic, as in FitBases).
  std::vector<double> sums(kChunks, 0.0);
  std::vector<double> counts(kChunks, 0.0);  // sums of the samples' weights
  tbb::parallel_for(size_t{0}, kChunks, [&](size_t chunk) {
    for (size_t v = ChunkBegin(nv, chunk); v < ChunkBegin(nv, chunk + 1); ++v) {
      for (const Observation& s : observations.OfVertex(v)) {
        // A bound is no measurement to judge by (its shortfall would decide every comparison
        // the RMSE makes, B included, as the held-out renders leave clipped pixels out too).
        if (s.censored != 0) continue;
        const common::Rgb p = PredictSample(materials, weights[v], normals[v], s, ambient);
        sums[chunk] += s.weight * (p - s.radiance.cast<double>().array()).square().sum();
        counts[chunk] += 3 * s.weight;
      }
    }
  });
  double sum = 0;
  double count = 0;
  for (size_t chunk = 0; chunk < kChunks; ++chunk) {
    sum += sums[chunk];
    count += counts[chunk];
  }
  return count > 0 ? std::sqrt(sum / count) : 0.0;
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
