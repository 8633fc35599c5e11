// The peak of a shiny lobe, where the photos clip. Near theta_h = 0 a measured metal or lacquer
// is tens of times brighter than white, so every 8-bit photo clips there and the censored
// samples (observations.h) say only "at least the clip". Among the tables that satisfy them the
// least-energy rule (BasisFitOptions::lobe_ridge) picks a flat top at the clip, which loses most
// of the lobe's light. Measured lobes continue the shape of their flanks into the peak (they are
// microfacet distributions), so the clipped bins are raised to the GGX or Beckmann lobe that
// fits the flanks just outside them: a prior where the photos have no say, never below what
// they showed.
#pragma once

#include <Eigen/Core>

#include "common/brdf/brdf.h"
#include "worker/svbrdf/fit.h"

namespace svbrdf::worker {

// How much of each basis' samples falls in each table bin (weight times the bin's interpolation
// share), apart for samples clipped in every channel and for the others: B x N each.
struct BinMass {
  Eigen::MatrixXd exact;
  Eigen::MatrixXd censored;
};
BinMass MassPerBin(const common::LobeModel& model, int num_bases, const VertexSamples& samples);

// What ContinueClippedPeaks did to one basis.
struct PeakContinuation {
  int basis = 0;
  int clipped_bins = 0;    // bins from theta_h = 0 where censored samples outweigh the others
  double alpha = 0;        // of the lobe fitted to the flanks
  bool ggx = true;         // GGX (else Beckmann)
  double peak_before = 0;  // T(0), channel mean
  double peak_after = 0;
};

// Raises the table bins at the peak that censored samples dominate (at least
// `min_clipped_bins` of them) to the analytic lobe fitted, in log space (one shape, a scale per
// channel), to the bins just outside (theta_h up to twice the clipped core's edge, weighted by T),
// when it follows them to 10%; the table stays non-increasing. Returns one record per basis
// changed.
std::vector<PeakContinuation> ContinueClippedPeaks(const BinMass& mass, int min_clipped_bins,
                                                   common::Materials* materials);

}  // namespace svbrdf::worker
