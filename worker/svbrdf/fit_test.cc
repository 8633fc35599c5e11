#include "worker/svbrdf/fit.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numbers>
#include <random>

#include "common/shapes/shapes.h"
#include "worker/svbrdf/normals.h"
#include "worker/svbrdf/peaks.h"
#include "worker/svbrdf/split.h"
#include "worker/svbrdf/svbrdf_options.h"

namespace svbrdf::worker {
namespace {

using common::Rgb;

common::Materials TruthMaterials() {
  common::Materials m;
  m.model.num_bins = 32;
  common::BasisBrdf a, b;
  a.diffuse = Rgb(0.7, 0.6, 0.5);
  a.specular = common::TabulateLobe(common::AnalyticLobe::kGgx, 0.2, Rgb::Constant(0.04), m.model);
  b.diffuse = Rgb(0.1, 0.2, 0.5);
  b.specular =
      common::TabulateLobe(common::AnalyticLobe::kBeckmann, 0.4, Rgb::Constant(0.03), m.model);
  m.bases = {a, b};
  return m;
}

struct Synthetic {
  common::Mesh mesh;
  std::vector<Eigen::Vector3d> normals;
  Weights weights;
  Observations obs;
};

// The weights of a point of the sphere MakeSynthetic makes.
using WeightsAt = std::function<std::vector<float>(const Eigen::Vector3d&)>;

// Two bases, the first over z > 0 and the second below, blended across the equator.
std::vector<float> Hemispheres(const Eigen::Vector3d& p) {
  const double w0 = 0.5 + 0.5 * std::tanh(8 * p.z() / 0.1);
  return {static_cast<float>(w0), static_cast<float>(1 - w0)};
}

// Every vertex seen from `views` random directions of its hemisphere with a co-located flash
// 1.5 cm off the lens (so theta_d is small but not 0), radiance = the truth's prediction. The
// camera is 0.4 m away, or, with a room light `ambient`, 0.3 to 0.5 m (g = r^2 then varies as
// it does around a real capture).
Synthetic MakeSynthetic(const common::Materials& truth, int views, unsigned seed,
                        const Eigen::Vector3f& ambient = Eigen::Vector3f::Zero(),
                        const WeightsAt& weights_at = Hemispheres) {
  Synthetic s;
  s.mesh = common::MakeIcosphere(0.1, 3);
  s.normals = s.mesh.normals;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  for (size_t v = 0; v < s.mesh.NumVertices(); ++v) {
    s.weights.push_back(weights_at(s.mesh.positions[v]));
    const Eigen::Vector3d n = s.normals[v];
    Eigen::Vector3d t = n.unitOrthogonal(), b = n.cross(t);
    for (int k = 0; k < views; ++k) {
      const double cos_o = 0.25 + 0.75 * u(rng), phi = 2 * std::numbers::pi * u(rng);
      const double sin_o = std::sqrt(1 - cos_o * cos_o);
      const Eigen::Vector3d to_viewer = cos_o * n + sin_o * (std::cos(phi) * t + std::sin(phi) * b);
      const double distance = ambient.isZero() ? 0.4 : 0.3 + 0.2 * u(rng);
      const Eigen::Vector3d eye = s.mesh.positions[v] + distance * to_viewer;
      const Eigen::Vector3d flash = eye + 0.015 * t;
      Observation o;
      o.vertex = static_cast<uint32_t>(v);
      o.photo = static_cast<uint32_t>(k);
      o.to_viewer = to_viewer.cast<float>();
      o.to_light = (flash - s.mesh.positions[v]).normalized().cast<float>();
      o.ambient_gain = static_cast<float>((flash - s.mesh.positions[v]).squaredNorm());
      o.radiance = PredictSample(truth, s.weights[v], n, o, ambient).cast<float>().matrix();
      s.obs.samples.push_back(o);
    }
  }
  s.obs.Index(s.mesh.NumVertices());
  return s;
}

constexpr int kAllChannels = -1;

// Relative error of basis b's lobe up to 60 degrees, in one channel or all three.
double LobeError(const common::Materials& fit, const common::Materials& truth, int b, int channel) {
  double err = 0, norm = 0;
  for (int k = 0; k < truth.model.num_bins; ++k) {
    if (truth.model.BinTheta(k) > 60 * std::numbers::pi / 180) break;
    for (int c = 0; c < 3; ++c) {
      if (channel != kAllChannels && c != channel) continue;
      err += std::pow(fit.bases[b].specular[k][c] - truth.bases[b].specular[k][c], 2);
      norm += std::pow(truth.bases[b].specular[k][c], 2);
    }
  }
  return std::sqrt(err / norm);
}

// Adds Gaussian noise of `sigma` to every sample's radiance.
void AddNoise(float sigma, unsigned seed, Synthetic* s) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.f, sigma);
  for (Observation& o : s->obs.samples)
    o.radiance += Eigen::Vector3f(noise(rng), noise(rng), noise(rng));
}

TEST(FitBasesTest, RecoversKnownBasesFromExactSamples) {
  const common::Materials truth = TruthMaterials();
  const Synthetic s = MakeSynthetic(truth, 12, 1);
  auto fit = FitBases({}, truth.model, 2, {s.obs, s.normals, s.weights});
  ASSERT_TRUE(fit.ok()) << fit.status();
  ASSERT_TRUE(fit->Validate().ok()) << fit->Validate();  // monotone, non-negative by construction
  // Observed theta_h reaches acos(0.25) ~ 75 deg; compare the lobes up to 60 deg.
  for (int b = 0; b < 2; ++b) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(fit->bases[b].diffuse[c], truth.bases[b].diffuse[c], 2e-3) << b << " " << c;
    }
    const double lobe_error = LobeError(*fit, truth, b, 1);
    std::printf("basis %d: lobe error %.2e relative, albedo %.4f vs %.4f\n", b, lobe_error,
                fit->bases[b].diffuse[1], truth.bases[b].diffuse[1]);
    EXPECT_LT(lobe_error, 0.02) << "basis " << b;
  }
  EXPECT_LT(ModelRmse(*fit, s.obs, s.normals, s.weights), 1e-3);
}

// The peaks clipped as a photo clips them: channels at or above `clip` become censored bounds
// at `clip` (dropped instead with `drop`). Returns how many samples were clipped.
size_t Clip(float clip, bool drop, Synthetic* s) {
  std::vector<Observation> kept;
  size_t clipped = 0;
  for (Observation o : s->obs.samples) {
    for (int c = 0; c < 3; ++c) {
      if (o.radiance[c] < clip) continue;
      o.radiance[c] = clip;
      o.censored |= 1 << c;
    }
    clipped += o.censored != 0;
    if (!(drop && o.censored)) kept.push_back(o);
  }
  s->obs.samples = kept;
  s->obs.Index(s->mesh.NumVertices());
  return clipped;
}

// Share of the clipped samples of `clipped` that `fit` predicts below 0.95 of their bound.
double ShareBelowBound(const common::Materials& fit, const Synthetic& clipped) {
  size_t n = 0, below = 0;
  for (const Observation& o : clipped.obs.samples) {
    if (!o.censored) continue;
    ++n;
    const Rgb p = PredictSample(fit, clipped.weights[o.vertex], clipped.normals[o.vertex], o);
    for (int c = 0; c < 3; ++c) {
      if (o.Censored(c) && p[c] < 0.95 * o.radiance[c]) {
        ++below;
        break;
      }
    }
  }
  return n ? static_cast<double>(below) / n : 0;
}

// A glossy basis with a warm albedo that clips in red near normal incidence, where its highlight
// is, as a photo clips it: dropped, those samples take their green and blue with them and the
// peak is left to the least-energy rule; censored, green and blue still measure it and red is
// held at the clip.
TEST(FitBasesTest, CensoredSamplesKeepWhatTheUnclippedChannelsSee) {
  common::Materials truth = TruthMaterials();
  truth.bases[0].diffuse = Rgb(0.9, 0.35, 0.15);
  truth.bases[0].specular =
      common::TabulateLobe(common::AnalyticLobe::kGgx, 0.22, Rgb::Constant(0.06), truth.model);
  const Synthetic exact = MakeSynthetic(truth, 24, 7);
  Synthetic censored = exact, dropped = exact;
  const float clip = 0.25f;  // red near normal incidence on the warm basis; green and blue never
  const size_t clipped = Clip(clip, /*drop=*/false, &censored);
  Clip(clip, /*drop=*/true, &dropped);
  ASSERT_GT(clipped, exact.obs.samples.size() / 50);
  ASSERT_LT(clipped, exact.obs.samples.size() / 2);

  auto without = FitBases({}, truth.model, 2, {dropped.obs, dropped.normals, dropped.weights});
  ASSERT_TRUE(without.ok()) << without.status();
  auto with = FitBases({}, truth.model, 2, {censored.obs, censored.normals, censored.weights});
  ASSERT_TRUE(with.ok()) << with.status();

  const double error_without = LobeError(*without, truth, 0, kAllChannels);
  const double error_with = LobeError(*with, truth, 0, kAllChannels);
  const double below_without = ShareBelowBound(*without, censored);
  const double below_with = ShareBelowBound(*with, censored);
  std::printf(
      "clipped %zu of %zu samples; lobe error %.3f dropped, %.3f censored; predicted "
      "below 0.95 x the clip %.3f dropped, %.3f censored\n",
      clipped, exact.obs.samples.size(), error_without, error_with, below_without, below_with);
  // Measured: 0.026 dropped, 0.019 censored (a broad lobe's peak follows from its flanks anyway;
  // the gain grows with how much of the lobe clips).
  EXPECT_LT(error_with, 0.85 * error_without);
  EXPECT_LT(error_with, 0.025);
  EXPECT_LT(below_with, 0.02);
  // The unclipped samples stay as well explained.
  EXPECT_LT(ModelRmse(*with, censored.obs, censored.normals, censored.weights), 2e-3);
}

// The light a table reflects under a light along the normal: integral T cos sin dtheta_h.
double LobeEnergy(const std::vector<Rgb>& table, const common::LobeModel& model) {
  double e = 0;
  for (int k = 1; k < model.num_bins; ++k) {
    const double t0 = model.BinTheta(k - 1), t1 = model.BinTheta(k), mid = (t0 + t1) / 2;
    e += (table[k - 1].mean() + table[k].mean()) / 2 * std::cos(mid) * std::sin(mid) * (t1 - t0);
  }
  return e;
}

// A measured-like metal peak (GGX alpha 0.05, T(0) ~ 100) cut flat at a fortieth of its height,
// as the least-energy rule leaves it where every photo clipped: continued from its flanks it gets
// its light back; a table no censored sample owns is left alone.
TEST(ContinueClippedPeaksTest, RestoresTheLightOfAClippedPeak) {
  common::Materials m;
  common::BasisBrdf metal;
  metal.specular =
      common::TabulateLobe(common::AnalyticLobe::kGgx, 0.05, Rgb(0.95, 0.78, 0.45), m.model);
  const std::vector<Rgb> truth = metal.specular;
  const double clip = truth[0].mean() / 40;
  const int n = m.model.num_bins;
  BinMass mass{Eigen::MatrixXd::Constant(2, n, 1.0), Eigen::MatrixXd::Zero(2, n)};
  int edge = 0;
  while (truth[edge].mean() > clip) ++edge;
  for (int k = 0; k < edge; ++k) {
    metal.specular[k] = metal.specular[edge];
    mass.censored(0, k) = 3;  // samples clipped in every channel own the peak's bins
  }
  m.bases = {metal, metal};  // the second: no censored sample
  const double flat = LobeEnergy(metal.specular, m.model), full = LobeEnergy(truth, m.model);
  const auto changed = ContinueClippedPeaks(mass, 3, &m);
  ASSERT_EQ(changed.size(), 1u);
  EXPECT_EQ(changed[0].basis, 0);
  EXPECT_EQ(changed[0].clipped_bins, edge);
  ASSERT_TRUE(m.Validate().ok()) << m.Validate();
  const double continued = LobeEnergy(m.bases[0].specular, m.model);
  std::printf(
      "clipped bins %d (theta_h < %.2f deg): energy %.4f flat, %.4f continued, %.4f true; "
      "alpha %.4f, T(0) %.1f (true %.1f)\n",
      edge, m.model.BinTheta(edge) * 180 / std::numbers::pi, flat, continued, full,
      changed[0].alpha, m.bases[0].specular[0].mean(), truth[0].mean());
  EXPECT_LT(flat, 0.5 * full);
  EXPECT_NEAR(continued, full, 0.05 * full);
  EXPECT_NEAR(changed[0].alpha, 0.05, 0.005);
  EXPECT_EQ(m.bases[1].specular[0].mean(), metal.specular[0].mean());
}

// The same through the fit: a metal-like peak that clips in every channel (T(0) ~ 40): censored
// alone the fit keeps a flat top and a fraction of the lobe's light; continued, nearly all of it.
TEST(FitBasesTest, ClippedPeakKeepsItsLightThroughTheFit) {
  common::Materials truth = TruthMaterials();
  truth.bases[0].specular =
      common::TabulateLobe(common::AnalyticLobe::kGgx, 0.05, Rgb::Constant(0.3), truth.model);
  Synthetic s = MakeSynthetic(truth, 48, 11);
  const size_t clipped = Clip(0.25f, /*drop=*/false, &s);
  ASSERT_GT(clipped, 50u);
  const auto fit = [&](bool continue_peaks) {
    BasisFitOptions options;
    options.continue_clipped_peaks = continue_peaks;
    auto m = FitBases(options, truth.model, 2, {s.obs, s.normals, s.weights});
    EXPECT_TRUE(m.ok()) << m.status();
    return LobeEnergy(m->bases[0].specular, truth.model);
  };
  const double full = LobeEnergy(truth.bases[0].specular, truth.model);
  const double flat = fit(false), continued = fit(true);
  std::printf("%zu clipped samples: lobe energy %.4f flat, %.4f continued, %.4f true\n", clipped,
              flat, continued, full);
  // Measured: 61% flat, 113% continued (32 bins: the core's edge at 9.4 degrees, three times
  // the lobe's width, so the continuation spans a factor of 130 in T).
  EXPECT_LT(flat, 0.7 * full);
  EXPECT_NEAR(continued, full, 0.2 * full);
}

// Observation::weight enters the fits and the RMSE: a bright outlier weighted 0 leaves the bases
// as the exact samples give them and the RMSE at theirs.
TEST(FitBasesTest, SampleWeightsDecideTheLeastSquares) {
  const common::Materials truth = TruthMaterials();
  Synthetic s = MakeSynthetic(truth, 12, 3);
  for (size_t i = 0; i < s.obs.samples.size(); i += 50) {
    s.obs.samples[i].radiance *= 5;  // misplaced highlights
    s.obs.samples[i].weight = 0;
  }
  auto fit = FitBases({}, truth.model, 2, {s.obs, s.normals, s.weights});
  ASSERT_TRUE(fit.ok()) << fit.status();
  for (int b = 0; b < 2; ++b) EXPECT_LT(LobeError(*fit, truth, b, 1), 0.02) << b;
  EXPECT_LT(ModelRmse(*fit, s.obs, s.normals, s.weights), 1e-3);
  for (size_t i = 0; i < s.obs.samples.size(); i += 50) s.obs.samples[i].weight = 1;
  EXPECT_GT(ModelRmse(*fit, s.obs, s.normals, s.weights), 0.01);
}

// Samples made through the footprint blur (each one (1 - a) x its vertex's prediction + a x the
// mean of its neighbours', with their weights and normals): FitBases with the same Footprint
// recovers the bases; without it the fit is biased.
TEST(FitBasesTest, FootprintUndoesTheBlurOfTheSamples) {
  const common::Materials truth = TruthMaterials();
  Synthetic s = MakeSynthetic(truth, 12, 2);
  const auto neighbours = VertexNeighbours(s.mesh);
  const double alpha = 0.5;
  for (Observation& o : s.obs.samples) {
    const size_t v = o.vertex;
    Eigen::Array3d mean = Eigen::Array3d::Zero();
    for (int j : neighbours[v]) mean += PredictSample(truth, s.weights[j], s.normals[j], o);
    mean /= neighbours[v].size();
    o.radiance = ((1 - alpha) * PredictSample(truth, s.weights[v], s.normals[v], o) + alpha * mean)
                     .cast<float>()
                     .matrix();
  }
  auto plain = FitBases({}, truth.model, 2, {s.obs, s.normals, s.weights});
  auto through =
      FitBases({}, truth.model, 2, {s.obs, s.normals, s.weights}, Footprint{&neighbours, alpha});
  ASSERT_TRUE(plain.ok() && through.ok());
  for (int b = 0; b < 2; ++b) {
    std::printf(
        "basis %d: lobe error %.2e with the footprint, %.2e without; albedo %.4f, %.4f "
        "vs %.4f\n",
        b, LobeError(*through, truth, b, 1), LobeError(*plain, truth, b, 1),
        through->bases[b].diffuse[1], plain->bases[b].diffuse[1], truth.bases[b].diffuse[1]);
    EXPECT_LT(LobeError(*through, truth, b, 1), 0.02) << "basis " << b;
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(through->bases[b].diffuse[c], truth.bases[b].diffuse[c], 2e-3) << b << " " << c;
    }
  }
  // The blur mixes the two materials: without the footprint their albedos are pulled together.
  EXPECT_GT(std::abs(plain->bases[1].diffuse[0] - truth.bases[1].diffuse[0]),
            5 * std::abs(through->bases[1].diffuse[0] - truth.bases[1].diffuse[0]));
  // A neighbour list of the wrong size is refused.
  const std::vector<std::vector<int>> short_list(3);
  EXPECT_FALSE(
      FitBases({}, truth.model, 2, {s.obs, s.normals, s.weights}, Footprint{&short_list, alpha})
          .ok());
}

// With noisy samples one table shared by the channels is closer to a white lobe than three
// tables fitted apart; a coloured highlight (a metal) needs grey_specular off.
TEST(FitBasesTest, GreySpecularSharesOneTableAcrossTheChannels) {
  const common::Materials truth = TruthMaterials();
  Synthetic s = MakeSynthetic(truth, 12, 4);
  AddNoise(0.002f, 11, &s);
  BasisFitOptions grey, rgb;
  rgb.grey_specular = false;
  auto fit_grey = FitBases(grey, truth.model, 2, {s.obs, s.normals, s.weights});
  auto fit_rgb = FitBases(rgb, truth.model, 2, {s.obs, s.normals, s.weights});
  ASSERT_TRUE(fit_grey.ok() && fit_rgb.ok());
  for (int b = 0; b < 2; ++b) {
    std::printf("basis %d, noisy samples: lobe error %.4f grey, %.4f per channel\n", b,
                LobeError(*fit_grey, truth, b, kAllChannels),
                LobeError(*fit_rgb, truth, b, kAllChannels));
    EXPECT_LT(LobeError(*fit_grey, truth, b, kAllChannels),
              0.8 * LobeError(*fit_rgb, truth, b, kAllChannels));
    for (const Rgb& t : fit_grey->bases[b].specular) {
      EXPECT_EQ(t[0], t[1]);
      EXPECT_EQ(t[0], t[2]);
    }
  }

  common::Materials metal = truth;
  metal.bases[0].specular =
      common::TabulateLobe(common::AnalyticLobe::kGgx, 0.2, Rgb(0.9, 0.6, 0.3), metal.model);
  const Synthetic m = MakeSynthetic(metal, 12, 5);
  auto metal_grey = FitBases(grey, metal.model, 2, {m.obs, m.normals, m.weights});
  auto metal_rgb = FitBases(rgb, metal.model, 2, {m.obs, m.normals, m.weights});
  ASSERT_TRUE(metal_grey.ok() && metal_rgb.ok());
  std::printf("coloured lobe, exact samples: lobe error %.4f grey, %.4f per channel\n",
              LobeError(*metal_grey, metal, 0, kAllChannels),
              LobeError(*metal_rgb, metal, 0, kAllChannels));
  EXPECT_LT(LobeError(*metal_rgb, metal, 0, kAllChannels), 0.03);
  EXPECT_GT(LobeError(*metal_grey, metal, 0, kAllChannels), 0.2);
}

// A broad weak lobe next to a shiny material: samples of the broad one near theta_h = 0 carry
// some of the neighbour's highlight. The flat top below a fraction of the lobe's own half width
// averages them with the samples around; a sharp lobe's flat top stays narrow and its peak is
// still recovered.
TEST(FitBasesTest, FlatTopScalesWithTheLobesOwnWidth) {
  common::Materials truth = TruthMaterials();
  truth.bases[0].specular =
      common::TabulateLobe(common::AnalyticLobe::kGgx, 0.1, Rgb::Constant(0.06), truth.model);
  Synthetic s = MakeSynthetic(truth, 24, 6);
  for (Observation& o : s.obs.samples) {
    const auto a = common::MakeBrdfAngles(s.normals[o.vertex], o.to_light.cast<double>(),
                                          o.to_viewer.cast<double>());
    // Basis 1 (Beckmann 0.4, peak ~0.06) picks up 0.01 of a neighbour's highlight within 2 deg.
    if (a && a->theta_h < 2 * std::numbers::pi / 180 && s.weights[o.vertex][1] > 0.9f) {
      o.radiance += Eigen::Vector3f::Constant(0.01f);
    }
  }
  BasisFitOptions scaled, fixed;
  fixed.lobe_flat_fraction = 0;
  auto fit_scaled = FitBases(scaled, truth.model, 2, {s.obs, s.normals, s.weights});
  auto fit_fixed = FitBases(fixed, truth.model, 2, {s.obs, s.normals, s.weights});
  ASSERT_TRUE(fit_scaled.ok() && fit_fixed.ok());
  const auto peak_error = [&](const common::Materials& fit, int b) {
    return std::abs(fit.bases[b].specular[0][1] / truth.bases[b].specular[0][1] - 1);
  };
  std::printf("broad lobe's peak: %.3f off with the scaled flat top, %.3f with 1 deg only\n",
              peak_error(*fit_scaled, 1), peak_error(*fit_fixed, 1));
  std::printf("sharp lobe: error %.4f (peak %.3f off) scaled, %.4f fixed\n",
              LobeError(*fit_scaled, truth, 0, kAllChannels), peak_error(*fit_scaled, 0),
              LobeError(*fit_fixed, truth, 0, kAllChannels));
  EXPECT_LT(peak_error(*fit_scaled, 1), 0.5 * peak_error(*fit_fixed, 1));
  EXPECT_LT(LobeError(*fit_scaled, truth, 0, kAllChannels), 0.05);
  EXPECT_LT(peak_error(*fit_scaled, 0), 0.05);
  BasisFitOptions bad;
  bad.lobe_flat_fraction = 1;
  EXPECT_FALSE(FitBases(bad, truth.model, 2, {s.obs, s.normals, s.weights}).ok());
}

// The sums are over fixed chunks added in order: one thread and four give the same bits.
TEST(FitBasesTest, SameResultWhateverTheThreadCount) {
  const common::Materials truth = TruthMaterials();
  Synthetic s = MakeSynthetic(truth, 12, 3);
  AddNoise(0.01f, 7, &s);
  const auto fit_with = [&](int threads) {
    tbb::task_arena arena(threads);
    absl::StatusOr<common::Materials> fit;
    double rmse = 0;
    arena.execute([&] {
      fit = FitBases({}, truth.model, 2, {s.obs, s.normals, s.weights});
      rmse = ModelRmse(truth, s.obs, s.normals, s.weights);
    });
    return std::pair{*fit, rmse};
  };
  const auto [one, rmse_one] = fit_with(1);
  // Several times: with a schedule-dependent sum, 1 run in 3 already differed.
  for (int repeat = 0; repeat < 5; ++repeat) {
    const auto [four, rmse_four] = fit_with(4);
    EXPECT_EQ(rmse_one, rmse_four);
    for (int b = 0; b < 2; ++b) {
      EXPECT_EQ(one.bases[b].diffuse.matrix(), four.bases[b].diffuse.matrix()) << "basis " << b;
      for (int k = 0; k < truth.model.num_bins; ++k) {
        EXPECT_EQ(one.bases[b].specular[k].matrix(), four.bases[b].specular[k].matrix())
            << "basis " << b << " bin " << k;
      }
    }
  }
}

TEST(FitWeightsTest, RecoversKnownWeightsAndFlagsHoles) {
  const common::Materials truth = TruthMaterials();
  Synthetic s = MakeSynthetic(truth, 8, 2);
  // Starve vertex 0 of samples: it must be reported as a hole and keep its initial weights.
  s.obs.samples.erase(
      std::remove_if(s.obs.samples.begin(), s.obs.samples.end(),
                     [](const Observation& o) { return o.vertex == 0 && o.photo > 0; }),
      s.obs.samples.end());
  s.obs.Index(s.mesh.NumVertices());
  const Weights initial(s.mesh.NumVertices(), std::vector<float>{0.5f, 0.5f});
  auto fit = FitWeights({}, truth, {s.obs, s.normals, initial});
  ASSERT_TRUE(fit.ok()) << fit.status();
  EXPECT_EQ(fit->holes, 1);
  EXPECT_EQ(fit->hole[0], 1);
  EXPECT_FLOAT_EQ(fit->weights[0][0], 0.5f);
  double worst = 0;
  for (size_t v = 1; v < s.mesh.NumVertices(); ++v) {
    EXPECT_NEAR(fit->weights[v][0] + fit->weights[v][1], 1.f, 1e-5f);
    worst = std::max(worst, std::abs(static_cast<double>(fit->weights[v][0]) - s.weights[v][0]));
  }
  EXPECT_LT(worst, 1e-4);
}

// A room light as bright as a quarter to a half of the flash's light on a white Lambertian: the
// joint fit finds it and the bases under it; held at zero the albedos take it up.
TEST(FitBasesTest, FitsTheRoomLightWithTheBases) {
  const common::Materials truth = TruthMaterials();
  const Eigen::Vector3f ambient(1.2f, 1.0f, 0.8f);  // x g ~ 0.1-0.3 against 1 / pi for the flash
  Synthetic s = MakeSynthetic(truth, 12, 4, ambient);
  AddNoise(0.002f, 5, &s);
  Eigen::Vector3f fitted = Eigen::Vector3f::Zero();
  auto fit = FitBases({}, truth.model, 2, {s.obs, s.normals, s.weights}, {}, &fitted);
  ASSERT_TRUE(fit.ok()) << fit.status();
  std::printf("room light fitted (%.4f, %.4f, %.4f), truth (%.2f, %.2f, %.2f)\n", fitted[0],
              fitted[1], fitted[2], ambient[0], ambient[1], ambient[2]);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(fitted[c], ambient[c], 0.03 * ambient[c]) << c;
  for (int b = 0; b < 2; ++b) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(fit->bases[b].diffuse[c], truth.bases[b].diffuse[c], 0.01) << b << " " << c;
    }
    EXPECT_LT(LobeError(*fit, truth, b, 1), 0.1) << "basis " << b;
  }
  EXPECT_LT(ModelRmse(*fit, s.obs, s.normals, s.weights, fitted), 0.0025);
  // Held at zero, the bases take the light up (measured: the first one's lobe flat and its
  // albedo 0.52 for 0.75) and explain the samples worse.
  auto held = FitBases({}, truth.model, 2, {s.obs, s.normals, s.weights});
  ASSERT_TRUE(held.ok()) << held.status();
  EXPECT_GT(std::abs(held->bases[0].diffuse[0] - truth.bases[0].diffuse[0]), 0.05);
  EXPECT_GT(ModelRmse(*held, s.obs, s.normals, s.weights),
            2 * ModelRmse(*fit, s.obs, s.normals, s.weights, fitted));
  // And the weights under the fitted light come back.
  const Weights even(s.mesh.NumVertices(), std::vector<float>{0.5f, 0.5f});
  auto weights = FitWeights({}, *fit, {s.obs, s.normals, even, fitted});
  ASSERT_TRUE(weights.ok()) << weights.status();
  double worst = 0;
  for (size_t v = 0; v < s.mesh.NumVertices(); ++v) {
    worst =
        std::max(worst, std::abs(static_cast<double>(weights->weights[v][0]) - s.weights[v][0]));
  }
  EXPECT_LT(worst, 0.03);
}

// Without room light in the samples the joint fit finds almost none, and the bases are those of
// the fit without the term.
TEST(FitBasesTest, FindsNoRoomLightWhereThereIsNone) {
  const common::Materials truth = TruthMaterials();
  Synthetic s = MakeSynthetic(truth, 12, 6);
  AddNoise(0.002f, 7, &s);
  Eigen::Vector3f fitted = Eigen::Vector3f::Constant(-1);
  auto fit = FitBases({}, truth.model, 2, {s.obs, s.normals, s.weights}, {}, &fitted);
  auto plain = FitBases({}, truth.model, 2, {s.obs, s.normals, s.weights});
  ASSERT_TRUE(fit.ok() && plain.ok());
  // 0.01 x g ~ 0.0016: a tenth of a percent of a white Lambertian's flash light.
  std::printf("room light fitted where there is none: (%.5f, %.5f, %.5f)\n", fitted[0], fitted[1],
              fitted[2]);
  for (int c = 0; c < 3; ++c) EXPECT_LT(fitted[c], 0.01f) << c;
  for (int c = 0; c < 3; ++c) EXPECT_GE(fitted[c], 0.f) << c;
  for (int b = 0; b < 2; ++b) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(fit->bases[b].diffuse[c], plain->bases[b].diffuse[c], 5e-3) << b << " " << c;
    }
  }
}

// Below the equator two materials of one dark albedo, a sharp lobe (x > 0) and a matte one;
// above it a bright one whose albedo varies (a blend of two bases). K-means of diffuse
// estimates spends its third cluster on the bright one's variation and leaves the dark two
// together, which the alternation does not part; the split of the B = 2 fit's dark basis by its
// lobe parts them, and that fit predicts unseen views far better.
TEST(SplitRunTest, PartsMaterialsOfOneAlbedoByTheirLobes) {
  common::Materials truth;
  truth.model.num_bins = 90;  // fine enough near 0 for the sharp lobe's peak
  common::BasisBrdf sharp, matte, light, lighter;
  sharp.diffuse = matte.diffuse = Rgb::Constant(0.05);
  sharp.specular =
      common::TabulateLobe(common::AnalyticLobe::kGgx, 0.08, Rgb::Constant(0.5), truth.model);
  matte.specular =
      common::TabulateLobe(common::AnalyticLobe::kGgx, 0.5, Rgb::Constant(0.005), truth.model);
  light.diffuse = Rgb(0.3, 0.25, 0.2);
  lighter.diffuse = Rgb(0.7, 0.6, 0.5);
  light.specular = lighter.specular =
      common::TabulateLobe(common::AnalyticLobe::kGgx, 0.3, Rgb::Constant(0.03), truth.model);
  truth.bases = {sharp, matte, light, lighter};
  const WeightsAt layout = [](const Eigen::Vector3d& p) {
    const float top = 0.5f + 0.5f * static_cast<float>(std::tanh(8 * p.z() / 0.1));
    const float dark_sharp = 0.5f + 0.5f * static_cast<float>(std::tanh(8 * p.x() / 0.1));
    const float lighter_share = 0.5f + 0.5f * static_cast<float>(std::sin(40 * p.y()));
    return std::vector<float>{(1 - top) * dark_sharp, (1 - top) * (1 - dark_sharp),
                              top * (1 - lighter_share), top * lighter_share};
  };
  Synthetic train = MakeSynthetic(truth, 12, 7, Eigen::Vector3f::Zero(), layout);
  Synthetic test = MakeSynthetic(truth, 6, 8, Eigen::Vector3f::Zero(), layout);
  AddNoise(0.0005, 1, &train);  // 4% of the dark albedo's L' at normal incidence
  AddNoise(0.0005, 2, &test);
  SvbrdfOptions options;
  options.refine_normals = false;
  const auto neighbours = VertexNeighbours(train.mesh);
  const FitProblem problem{
      &options, &train.mesh, &neighbours, &train.normals, &train.obs, &test.obs, 0};
  const auto run = [&](FitRun fit) {
    EXPECT_TRUE(Continue(problem, {5, 0}, {}, {}, &fit).ok());
    return fit;
  };
  // B = 2, 3 as the B trials make them: the better of k-means and the split of the B - 1 fit.
  std::vector<FitRun> kmeans, chosen;
  std::vector<std::string> splits;
  for (int b = 1; b <= 3; ++b) {
    kmeans.push_back(run(ClusteredRun(b, train.obs, train.normals, train.normals, {})));
    chosen.push_back(kmeans.back());
    if (b == 1) continue;
    std::string description;
    std::optional<FitRun> split = SplitRun(problem, chosen[b - 2], train.normals, {}, &description);
    splits.push_back(description);
    if (!split) continue;
    const FitRun fit = run(std::move(*split));
    if (fit.best.test_rmse < chosen.back().best.test_rmse) chosen.back() = fit;
  }
  for (int b = 2; b <= 3; ++b) {
    std::printf("B=%d: test RMSE k-means %.5f, chosen %.5f after %s\n", b,
                kmeans[b - 1].best.test_rmse, chosen[b - 1].best.test_rmse, splits[b - 2].c_str());
  }
  // The share of the dark vertices (not mixtures) on whose side of the two materials' weights
  // a fit's bases are parted the same way, at best over pairs of its bases.
  const auto parted = [&](const Weights& weights) {
    double best = 0;
    for (int a = 0; a < 3; ++a) {
      for (int c = 0; c < 3; ++c) {
        if (a == c) continue;
        int agree = 0, dark = 0;
        for (size_t v = 0; v < train.mesh.NumVertices(); ++v) {
          const auto& w = train.weights[v];
          if (w[0] + w[1] < 0.9f || std::abs(w[0] - w[1]) < 0.8f) continue;
          ++dark;
          agree += (weights[v][a] > weights[v][c]) == (w[0] > w[1]);
        }
        best = std::max(best, static_cast<double>(agree) / dark);
      }
    }
    return best;
  };
  // The held-out RMSE is decided by single samples within a degree or two of the sharp peak,
  // which 12 views a vertex hardly reach in training: judged beyond 2 degrees.
  Observations off_peak;
  for (const Observation& o : test.obs.samples) {
    const Eigen::Vector3d h = (o.to_light + o.to_viewer).normalized().cast<double>();
    if (h.dot(test.normals[o.vertex]) < std::cos(2 * std::numbers::pi / 180)) {
      off_peak.samples.push_back(o);
    }
  }
  off_peak.Index(test.mesh.NumVertices());
  const auto off_peak_rmse = [&](const FitRun& fit) {
    return ModelRmse(fit.best.materials, off_peak, fit.best.normals, fit.best.weights,
                     fit.best.ambient);
  };
  std::printf(
      "dark vertices parted: k-means B=3 %.3f, chosen B=3 %.3f; held-out RMSE beyond 2 "
      "degrees %.5f, %.5f\n",
      parted(kmeans[2].best.weights), parted(chosen[2].best.weights), off_peak_rmse(kmeans[2]),
      off_peak_rmse(chosen[2]));
  EXPECT_GT(parted(chosen[2].best.weights), 0.9);
  EXPECT_LT(off_peak_rmse(chosen[2]), 0.5 * off_peak_rmse(kmeans[2]));
}

TEST(FitTest, RejectsMismatchedInputs) {
  const common::Materials truth = TruthMaterials();
  const Synthetic s = MakeSynthetic(truth, 2, 3);
  Weights short_weights(3, std::vector<float>{1.f, 0.f});
  EXPECT_FALSE(FitBases({}, truth.model, 2, {s.obs, s.normals, short_weights}).ok());
  EXPECT_FALSE(FitWeights({}, truth, {s.obs, s.normals, short_weights}).ok());
}

// DeblurWeights against the blur it models: two materials split by the plane z = 0 on a sphere,
// blurred by w -> (1 - a) w + a mean_neighbours(w); one step with the same a must bring the
// weights back toward the truth, stay on the simplex and leave holes alone.
TEST(DeblurWeightsTest, UndoesANeighbourBlurToFirstOrder) {
  const common::Mesh mesh = common::MakeIcosphere(0.1, 4);
  const auto neighbours = VertexNeighbours(mesh);
  const size_t nv = mesh.NumVertices();
  Weights truth(nv, std::vector<float>(2));
  for (size_t v = 0; v < nv; ++v) {
    const float w0 = mesh.positions[v].z() > 0 ? 1.f : 0.f;
    truth[v] = {w0, 1.f - w0};
  }
  const double alpha = 0.5;
  Weights blurred = truth;
  for (size_t v = 0; v < nv; ++v) {
    for (int b = 0; b < 2; ++b) {
      double mean = 0;
      for (int j : neighbours[v]) mean += truth[j][b];
      mean /= neighbours[v].size();
      blurred[v][b] = static_cast<float>((1 - alpha) * truth[v][b] + alpha * mean);
    }
  }
  std::vector<uint8_t> hole(nv, 0);
  hole[7] = 1;
  const std::vector<float> hole_before = blurred[7];
  Weights deblurred = blurred;
  DeblurWeights(neighbours, hole, alpha, &deblurred);
  const auto error = [&](const Weights& w) {
    double sum = 0;
    for (size_t v = 0; v < nv; ++v) sum += std::pow(w[v][0] - truth[v][0], 2);
    return std::sqrt(sum / nv);
  };
  std::printf("weight RMS error: blurred %.4f, deblurred %.4f\n", error(blurred), error(deblurred));
  EXPECT_LT(error(deblurred), 0.6 * error(blurred));
  for (size_t v = 0; v < nv; ++v) {
    EXPECT_GE(std::min(deblurred[v][0], deblurred[v][1]), 0.f);
    EXPECT_NEAR(deblurred[v][0] + deblurred[v][1], 1.f, 1e-5);
  }
  EXPECT_EQ(deblurred[7], hole_before);
  Weights unchanged = blurred;
  DeblurWeights(neighbours, hole, 0.0, &unchanged);  // alpha 0: off
  EXPECT_EQ(unchanged, blurred);
  // Per vertex: the same strength everywhere is the scalar step; 0 leaves a vertex alone.
  std::vector<double> strengths(nv, alpha);
  strengths[11] = 0;
  Weights per_vertex = blurred;
  DeblurWeights(neighbours, hole, strengths, &per_vertex);
  for (size_t v = 0; v < nv; ++v) {
    EXPECT_EQ(per_vertex[v], v == 11 ? blurred[v] : deblurred[v]) << v;
  }
}

}  // namespace
}  // namespace svbrdf::worker
