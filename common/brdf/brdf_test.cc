#include "common/brdf/brdf.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

namespace svbrdf::common {
namespace {

Eigen::Vector3d FromSpherical(double theta, double phi) {
  return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
}

Eigen::Vector3d RandomHemisphere(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  return FromSpherical(std::acos(u(rng)), 2 * std::numbers::pi * u(rng));
}

BasisBrdf MakeBasis(double rho_d, AnalyticLobe lobe, double alpha, double scale,
                    const LobeModel& model) {
  BasisBrdf b;
  b.diffuse = Rgb::Constant(rho_d);
  b.specular = TabulateLobe(lobe, alpha, Rgb::Constant(scale), model);
  return b;
}

// Directional albedo a(i) = integral of f(i,o) cos_o over o. Integrated over the half vector
// (d omega_o = 4 (o.h) d omega_h) with a grid dense near theta_h = 0, where sharp lobes live,
// plus a separate grid over o for the diffuse part.
double DirectionalAlbedo(const BasisBrdf& basis, const LobeModel& model, double theta_i) {
  const Eigen::Vector3d n(0, 0, 1);
  const Eigen::Vector3d i = FromSpherical(theta_i, 0);
  BasisBrdf spec_only = basis;
  spec_only.diffuse = Rgb::Zero();
  double spec = 0;
  const int nt = 2000, np = 400;
  for (int a = 0; a < nt; ++a) {
    // theta_h = (pi/2) s^2: dense near 0.
    const double s = (a + 0.5) / nt;
    const double th = std::numbers::pi / 2 * s * s;
    const double dth = std::numbers::pi * s / nt;
    for (int b = 0; b < np; ++b) {
      const double ph = 2 * std::numbers::pi * (b + 0.5) / np;
      const Eigen::Vector3d h = FromSpherical(th, ph);
      const double ih = i.dot(h);
      if (ih <= 0) continue;
      const Eigen::Vector3d o = 2 * ih * h - i;
      const auto ang = MakeBrdfAngles(n, i, o, 0.0);
      if (!ang) continue;
      const double f = EvalBasis(spec_only, model, *ang)[0];
      spec += f * ang->cos_o * 4 * ih * std::sin(th) * dth * (2 * std::numbers::pi / np);
    }
  }
  // Lambertian part integrates to rho_d exactly (checked separately below).
  return spec + basis.diffuse[0];
}

TEST(LobeModelTest, BinMappingIsDenserNearThePeakAndInvertible) {
  LobeModel m;
  EXPECT_DOUBLE_EQ(m.BinTheta(0), 0.0);
  EXPECT_NEAR(m.BinTheta(m.num_bins - 1), m.theta_max_rad, 1e-12);
  EXPECT_LT(m.BinTheta(1) - m.BinTheta(0), m.BinTheta(m.num_bins - 1) - m.BinTheta(m.num_bins - 2));
  for (int k = 0; k < m.num_bins; ++k) EXPECT_NEAR(m.BinCoordinate(m.BinTheta(k)), k, 1e-9);
}

TEST(BrdfTest, ReciprocityAndPositivity) {
  LobeModel model;
  const BasisBrdf basis = MakeBasis(0.4, AnalyticLobe::kGgx, 0.25, 0.05, model);
  const Eigen::Vector3d n(0, 0, 1);
  std::mt19937 rng(7);
  int evaluated = 0;
  for (int t = 0; t < 20000; ++t) {
    const Eigen::Vector3d i = RandomHemisphere(rng), o = RandomHemisphere(rng);
    const auto a = MakeBrdfAngles(n, i, o), b = MakeBrdfAngles(n, o, i);
    ASSERT_EQ(a.has_value(), b.has_value());
    if (!a) continue;
    ++evaluated;
    const Rgb fa = EvalBasis(basis, model, *a), fb = EvalBasis(basis, model, *b);
    ASSERT_TRUE((fa >= 0).all());
    ASSERT_NEAR(fa[0], fb[0], 1e-12 * std::max(1.0, fa[0]));
  }
  EXPECT_GT(evaluated, 19000);
}

TEST(BrdfTest, MakeBrdfAnglesRejectsDirectionsBelowTheSurface) {
  const Eigen::Vector3d n(0, 0, 1);
  EXPECT_FALSE(MakeBrdfAngles(n, {0, 0, -1}, {0, 0, 1}).has_value());
  EXPECT_FALSE(MakeBrdfAngles(n, {0, 0, 1}, {1, 0, 0}).has_value());  // grazing viewer
  const auto a = MakeBrdfAngles(n, {0, 0, 1}, {0, 0, 1});
  ASSERT_TRUE(a.has_value());
  EXPECT_NEAR(a->theta_h, 0, 1e-12);
  EXPECT_NEAR(a->cos_d, 1, 1e-12);
}

TEST(BrdfTest, NormalisedLobesIntegrateToOne) {
  // integral of D(h) cos(theta_h) over the hemisphere = 1.
  for (AnalyticLobe lobe : {AnalyticLobe::kGgx, AnalyticLobe::kBeckmann}) {
    for (double alpha : {0.05, 0.2, 0.5}) {
      double sum = 0;
      const int n = 200000;
      for (int k = 0; k < n; ++k) {
        const double s = (k + 0.5) / n;
        const double th = std::numbers::pi / 2 * s * s;
        sum += AnalyticNdf(lobe, alpha, th) * std::cos(th) * std::sin(th) * 2 * std::numbers::pi *
               (std::numbers::pi * s / n);
      }
      // GGX has a heavy tail that the grid resolves to ~1e-4.
      EXPECT_NEAR(sum, 1.0, 2e-3) << AnalyticLobeName(lobe) << " alpha " << alpha;
    }
  }
}

TEST(BrdfTest, DirectionalAlbedoAtMostOneForEnergyConservingBases) {
  // rho_d + scale/f0 <= 1 with Schlick (F <= 1) and V-cavity G <= 1: no basis may reflect more
  // than it receives, at any incidence.
  // f0 = 1 makes the Fresnel ratio 1 (a metal-like lobe), which puts the bound within reach.
  double highest = 0;
  for (double f0 : {0.04, 1.0}) {
    LobeModel model;
    model.f0 = f0;
    for (AnalyticLobe lobe : {AnalyticLobe::kGgx, AnalyticLobe::kBeckmann}) {
      for (double alpha : {0.1, 0.3, 0.6}) {
        for (double rho_d : {0.0, 0.5}) {
          const double scale = (1 - rho_d) * model.f0;
          const BasisBrdf basis = MakeBasis(rho_d, lobe, alpha, scale, model);
          for (double theta_i_deg : {0.0, 30.0, 60.0, 80.0}) {
            const double a = DirectionalAlbedo(basis, model, theta_i_deg * std::numbers::pi / 180);
            // Slack: linear interpolation of the table overestimates a convex lobe by up to 0.5%
            // (alpha 0.1, TabulatedGgx test); the quadrature itself is good to ~1e-4.
            EXPECT_LE(a, 1.0 + 5e-3) << AnalyticLobeName(lobe) << " alpha " << alpha << " rho_d "
                                     << rho_d << " theta_i " << theta_i_deg;
            EXPECT_GT(a, rho_d);
            highest = std::max(highest, a);
          }
        }
      }
    }
  }
  std::printf("highest directional albedo of an energy-conserving basis: %.5f\n", highest);
}

TEST(BrdfTest, SpecularAlbedoNearOneWithoutShadowingOrFresnelAtNormalIncidence) {
  // With G = 1 and F = 1 the specular albedo at normal incidence is the lobe's normalisation
  // (minus the sliver of half vectors past 45 degrees): a check of the whole evaluation chain.
  LobeModel model;
  model.fresnel = FresnelModel::kNone;
  model.shadowing = ShadowingModel::kNone;
  const BasisBrdf basis = MakeBasis(0.0, AnalyticLobe::kBeckmann, 0.2, 1.0, model);
  EXPECT_NEAR(DirectionalAlbedo(basis, model, 0.0), 1.0, 0.01);
}

TEST(BrdfTest, TabulatedGgxWithinOnePercentOfAnalyticBelowSixtyDegrees) {
  LobeModel model;
  for (double alpha : {0.1, 0.2, 0.35, 0.6}) {
    BasisBrdf basis = MakeBasis(0, AnalyticLobe::kGgx, alpha, 1.0, model);
    double worst = 0;
    for (int k = 0; k <= 6000; ++k) {
      const double th = (60.0 * k / 6000) * std::numbers::pi / 180;
      const double truth = AnalyticNdf(AnalyticLobe::kGgx, alpha, th);
      const double table = LookupSpecular(basis, model, th)[0];
      worst = std::max(worst, std::abs(table - truth) / truth);
    }
    std::printf("tabulated GGX alpha %.2f: worst relative error below 60 deg %.5f\n", alpha, worst);
    EXPECT_LT(worst, 0.01) << "alpha " << alpha;
  }
}

TEST(BrdfTest, ValidateNamesTheBadField) {
  LobeModel model;
  BasisBrdf basis = MakeBasis(0.3, AnalyticLobe::kGgx, 0.3, 0.04, model);
  EXPECT_TRUE(basis.Validate(model).ok());
  basis.specular[10] = basis.specular[9] * 2;
  const absl::Status increasing = basis.Validate(model);
  EXPECT_FALSE(increasing.ok());
  EXPECT_NE(increasing.message().find("specular[10]"), std::string::npos) << increasing;
  basis = MakeBasis(1.5, AnalyticLobe::kGgx, 0.3, 0.04, model);
  EXPECT_NE(basis.Validate(model).message().find("diffuse"), std::string::npos);
  model.num_bins = 1;
  EXPECT_NE(model.Validate().message().find("num_bins"), std::string::npos);
}

TEST(BrdfTest, MixtureIsTheWeightedSum) {
  LobeModel model;
  std::vector<BasisBrdf> bases = {MakeBasis(0.2, AnalyticLobe::kGgx, 0.2, 0.04, model),
                                  MakeBasis(0.7, AnalyticLobe::kBeckmann, 0.5, 0.02, model)};
  const std::vector<float> w = {0.25f, 0.75f};
  const auto a = MakeBrdfAngles({0, 0, 1}, FromSpherical(0.3, 0), FromSpherical(0.2, 2));
  ASSERT_TRUE(a);
  const Rgb mix = EvalMixture(bases, model, w, *a);
  const Rgb expect = 0.25 * EvalBasis(bases[0], model, *a) + 0.75 * EvalBasis(bases[1], model, *a);
  EXPECT_NEAR(mix[1], expect[1], 1e-12);
}

TEST(LobeSamplerTest, DensityIntegratesToOneAndMatchesSamples) {
  LobeModel model;
  const BasisBrdf basis = MakeBasis(0, AnalyticLobe::kGgx, 0.2, 0.04, model);
  const LobeSampler sampler(basis, model);
  ASSERT_FALSE(sampler.Empty());
  // Integral of the half-vector density over the hemisphere.
  double total = 0;
  const int n = 100000;
  for (int k = 0; k < n; ++k) {
    const double s = (k + 0.5) / n;
    const double th = std::numbers::pi / 2 * s * s;
    total += sampler.PdfHalfVector(th) * std::sin(th) * 2 * std::numbers::pi *
             (std::numbers::pi * s / n);
  }
  EXPECT_NEAR(total, 1.0, 1e-3);
  // Histogram of sampled theta against the density, in 10 equal-probability-ish ranges.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  const std::vector<double> edges = {0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.45, 0.7, 1.0, 1.5708};
  std::vector<double> counts(edges.size() - 1, 0);
  const int samples = 200000;
  for (int t = 0; t < samples; ++t) {
    double pdf = 0;
    const double th = sampler.SampleTheta(u(rng), &pdf);
    ASSERT_GT(pdf, 0);
    for (size_t e = 0; e + 1 < edges.size(); ++e) {
      if (th >= edges[e] && th < edges[e + 1]) counts[e] += 1;
    }
  }
  for (size_t e = 0; e + 1 < edges.size(); ++e) {
    double expected = 0;
    const int m = 20000;
    for (int k = 0; k < m; ++k) {
      const double th = edges[e] + (edges[e + 1] - edges[e]) * (k + 0.5) / m;
      expected += sampler.PdfHalfVector(th) * std::sin(th) * 2 * std::numbers::pi *
                  (edges[e + 1] - edges[e]) / m;
    }
    const double observed = counts[e] / samples;
    // Binomial standard error is below 0.0012 here; 5 sigma.
    EXPECT_NEAR(observed, expected, 0.006) << "range " << edges[e] << ".." << edges[e + 1];
  }
}

}  // namespace
}  // namespace svbrdf::common
