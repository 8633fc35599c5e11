#include "worker/svbrdf/peaks.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace svbrdf::worker {
namespace {

// The flanks fitted: theta_h from the clipped core's edge to twice it (at least 2 degrees past
// it), and the alphas tried, log-spaced.
constexpr double kWindowFactor = 2;
constexpr double kMinWindowRad = 2 * std::numbers::pi / 180;
constexpr double kMinAlpha = 0.003, kMaxAlpha = 1.0;
constexpr int kAlphas = 160;
// The flank must follow the fitted lobe to within this RMS of log T (10%).
constexpr double kMaxRmsLogError = 0.1;

// The best lobe through bins [first, last] of `table` (all channels, one shape, a scale per
// channel) by least squares on log T; false when fewer than 3 bins carry light.
struct FlankFit {
  common::AnalyticLobe lobe = common::AnalyticLobe::kGgx;
  double alpha = 0;
  common::Rgb log_scale = common::Rgb::Zero();
  double rms_log_error = 0;  // of the fit over the flank's bins
};
bool FitFlank(const std::vector<common::Rgb>& table, const common::LobeModel& model, int first,
              int last, FlankFit* out) {
  double best = std::numeric_limits<double>::infinity();
  for (common::AnalyticLobe lobe : {common::AnalyticLobe::kGgx, common::AnalyticLobe::kBeckmann}) {
    for (int i = 0; i < kAlphas; ++i) {
      const double alpha = kMinAlpha * std::pow(kMaxAlpha / kMinAlpha, i / (kAlphas - 1.0));
      double err = 0;
      common::Rgb log_scale;
      bool usable = true;
      for (int c = 0; c < 3 && usable; ++c) {
        // Weighted by T: the far flank is small and least sure (the least-energy rule and the
        // diffuse term share it), the bins at the core's edge are what the peak continues.
        std::vector<double> r, w;
        for (int k = first; k <= last; ++k) {
          const double d = common::AnalyticNdf(lobe, alpha, model.BinTheta(k));
          if (!(table[k][c] > 0 && d > 0)) continue;
          r.push_back(std::log(table[k][c] / d));
          w.push_back(table[k][c] / table[first][c]);
        }
        if (r.size() < 3) {
          usable = false;
          break;
        }
        double mean = 0, sum_w = 0;
        for (size_t i = 0; i < r.size(); ++i) {
          mean += w[i] * r[i];
          sum_w += w[i];
        }
        mean /= sum_w;
        log_scale[c] = mean;
        for (size_t i = 0; i < r.size(); ++i) err += w[i] * (r[i] - mean) * (r[i] - mean) / sum_w;
      }
      if (usable && err < best) {
        best = err;
        *out = {lobe, alpha, log_scale, 0};
        out->rms_log_error = std::sqrt(err / 3);
      }
    }
  }
  return std::isfinite(best);
}

}  // namespace

BinMass MassPerBin(const common::LobeModel& model, int num_bases, const VertexSamples& samples) {
  const int n = model.num_bins;
  BinMass mass{Eigen::MatrixXd::Zero(num_bases, n), Eigen::MatrixXd::Zero(num_bases, n)};
  const Observations& observations = samples.observations;
  for (size_t v = 0; v < observations.NumVertices(); ++v) {
    for (const Observation& s : observations.OfVertex(v)) {
      const auto a = common::MakeBrdfAngles(samples.normals[v], s.to_light.cast<double>(),
                                            s.to_viewer.cast<double>());
      if (!a || a->theta_h > model.theta_max_rad) continue;
      const double x = model.BinCoordinate(a->theta_h);
      const int k = std::min(static_cast<int>(x), n - 2);
      const double t = std::clamp(x - k, 0.0, 1.0);
      // A sample clipped in some channels still measures the others (and a grey table).
      Eigen::MatrixXd& m = s.censored == 0b111 ? mass.censored : mass.exact;
      for (int b = 0; b < num_bases; ++b) {
        const double w = samples.weights[v][b];
        m(b, k) += w * (1 - t);
        m(b, k + 1) += w * t;
      }
    }
  }
  return mass;
}

std::vector<PeakContinuation> ContinueClippedPeaks(const BinMass& mass, int min_clipped_bins,
                                                   common::Materials* materials) {
  const common::LobeModel& model = materials->model;
  const int n = model.num_bins;
  std::vector<PeakContinuation> changed;
  for (int b = 0; b < static_cast<int>(materials->bases.size()); ++b) {
    // The clipped core: from theta_h = 0 up to the last bin where censored samples outweigh the
    // others, before the first bin the others own (bins no sample reached pass).
    int last_clipped = -1;
    for (int k = 0; k < n; ++k) {
      if (mass.censored(b, k) > mass.exact(b, k)) {
        last_clipped = k;
      } else if (mass.exact(b, k) > 0) {
        break;
      }
    }
    const int edge = last_clipped + 1;
    if (edge < min_clipped_bins || edge >= n - 3) continue;
    const double edge_rad = model.BinTheta(edge);
    int last = edge;
    while (last + 1 < n - 1 && model.BinTheta(last + 1) <=
                                   std::max(kWindowFactor * edge_rad, edge_rad + kMinWindowRad)) {
      ++last;
    }
    std::vector<common::Rgb>& table = materials->bases[b].specular;
    FlankFit fit;
    // A flank no microfacet lobe follows (noise, two materials' highlights) says nothing of the
    // peak: left flat.
    if (!FitFlank(table, model, edge, last, &fit) || fit.rms_log_error > kMaxRmsLogError) continue;
    PeakContinuation record{
        b, edge, fit.alpha, fit.lobe == common::AnalyticLobe::kGgx, table[0].mean(), 0};
    const common::Rgb scale = fit.log_scale.exp();
    for (int k = 0; k < edge; ++k) {
      const double d = common::AnalyticNdf(fit.lobe, fit.alpha, model.BinTheta(k));
      table[k] = table[k].max(scale * d);
    }
    // Keep the contract (non-increasing) where the continuation meets the flank.
    for (int k = n - 2; k >= 0; --k) table[k] = table[k].max(table[k + 1]);
    record.peak_after = table[0].mean();
    if (record.peak_after > record.peak_before) changed.push_back(record);
  }
  return changed;
}

}  // namespace svbrdf::worker
