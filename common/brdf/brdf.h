// The basis BRDF model of the native model (docs/FORMATS.md): per basis a Lambertian albedo plus a
// tabulated 1D specular lobe T(theta_h) in the Cook-Torrance form
//   f_b(i,o) = rho_d / pi + T(theta_h) G(n,i,o) [F(theta_d) / F(0)] / (4 (n.i)(n.o)).
// Under a co-located flash theta_d ~ 0, so F(0) folds into T; the Fresnel ratio only matters for
// lights away from the camera. Everything here is evaluated from angles (BrdfAngles); the one
// place that turns world vectors into angles, rejecting degenerate configurations, is
// MakeBrdfAngles (the pbrt "BSDF owns the frame" split).
#pragma once

#include <Eigen/Core>
#include <numbers>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace svbrdf::common {

using Rgb = Eigen::Array3d;  // linear RGB

enum class FresnelModel { kNone, kSchlick };
enum class ShadowingModel { kNone, kVCavity };

// The shared parameters of every basis ("model" in materials.json).
struct LobeModel {
  // Number of table entries N (>= 2).
  int num_bins = 90;
  // theta_h of the last bin, radians, in (0, pi/2]. T is 0 beyond it.
  double theta_max_rad = std::numbers::pi / 2;
  // Fresnel ratio F(theta_d)/F(0) for theta_d > 0; Schlick with normal-incidence reflectance f0.
  FresnelModel fresnel = FresnelModel::kSchlick;
  double f0 = 0.04;  // in (0, 1]
  ShadowingModel shadowing = ShadowingModel::kVCavity;

  // theta_h of bin k: theta_max (k/(N-1))^2 (denser near the peak).
  double BinTheta(int k) const;
  // Continuous bin coordinate of theta_h, in [0, N-1] for theta_h in [0, theta_max].
  double BinCoordinate(double theta_h_rad) const;
  // Names the bad field ("model.num_bins must be >= 2, got 1").
  absl::Status Validate() const;
};

// One basis material.
struct BasisBrdf {
  Rgb diffuse = Rgb::Zero();  // rho_d, linear RGB albedo in [0, 1]
  std::vector<Rgb> specular;  // T(theta_h_k), N entries, >= 0, non-increasing in k

  // Names the bad field, e.g. "specular[12] increases over specular[11]".
  absl::Status Validate(const LobeModel& model) const;
};

// The materials of a model: shared lobe parameters plus B bases (materials.json).
struct Materials {
  LobeModel model;
  std::vector<BasisBrdf> bases;
  absl::Status Validate() const;  // "bases[1].specular[4] ..."
};

// Angles of one (n, i, o) configuration; i toward the light, o toward the viewer.
struct BrdfAngles {
  double cos_i = 1;    // n . i, > 0
  double cos_o = 1;    // n . o, > 0
  double cos_h = 1;    // n . h
  double cos_d = 1;    // i . h = o . h
  double theta_h = 0;  // acos(cos_h), radians
};

// Computes the angles from unit world vectors; nullopt when i or o is below the surface or within
// `min_cos` of grazing (such samples carry no usable signal and would divide by ~0).
std::optional<BrdfAngles> MakeBrdfAngles(const Eigen::Vector3d& normal,
                                         const Eigen::Vector3d& to_light,
                                         const Eigen::Vector3d& to_viewer, double min_cos = 1e-4);

// T(theta_h) by linear interpolation in the bin coordinate; 0 beyond theta_max.
Rgb LookupSpecular(const BasisBrdf& basis, const LobeModel& model, double theta_h_rad);

// Cook-Torrance V-cavity shadowing-masking G (or 1 for kNone).
double Shadowing(const LobeModel& model, const BrdfAngles& a);
// F(theta_d) / F(0) (or 1 for kNone).
double FresnelRatio(const LobeModel& model, double cos_d);

// f_b(i, o) in 1/sr.
Rgb EvalBasis(const BasisBrdf& basis, const LobeModel& model, const BrdfAngles& a);

// sum_b w_b f_b(i, o); weights.size() == bases.size().
Rgb EvalMixture(std::span<const BasisBrdf> bases, const LobeModel& model,
                std::span<const float> weights, const BrdfAngles& a);

// Analytic microfacet distributions, normalised so that the integral of D(h) (n.h) over the
// hemisphere of h is 1. `alpha` is the usual width parameter (> 0).
enum class AnalyticLobe { kGgx, kBeckmann };
double AnalyticNdf(AnalyticLobe lobe, double alpha, double theta_h_rad);
std::string AnalyticLobeName(AnalyticLobe lobe);

// Tabulates T_k = scale * D(theta_h_k): `scale` is the lobe's specular reflectance at normal
// incidence (F(0) times the fraction of the surface that is specular), so the basis conserves
// energy when rho_d + scale / f0 <= 1 with Schlick (F <= 1 everywhere).
std::vector<Rgb> TabulateLobe(AnalyticLobe lobe, double alpha, const Rgb& scale,
                              const LobeModel& model);

// Samples half vectors from a table's luminance weighted by cos(theta_h) sin(theta_h), so that
// rendering can importance-sample the lobe. Stateless after construction; thread-safe.
class LobeSampler {
 public:
  LobeSampler(const BasisBrdf& basis, const LobeModel& model);
  // True when the table is all zero (nothing to sample).
  bool Empty() const { return total_ <= 0; }
  // Approximate specular albedo at normal incidence (G = F = 1): 2 pi * integral of
  // Lum(T) cos sin dtheta. Used to choose between lobes when sampling a mixture.
  double Albedo() const;
  // Maps u1 in [0,1) to theta_h and returns it; `pdf_theta` gets its density in theta (1/rad).
  double SampleTheta(double u1, double* pdf_theta) const;
  // Density over the solid angle of the half vector at theta_h (1/sr), phi uniform.
  double PdfHalfVector(double theta_h_rad) const;

 private:
  LobeModel model_;
  std::vector<double> bin_weight_;  // mass of [k, k+1) in bin coordinate
  std::vector<double> cdf_;         // size N, cdf_[0] = 0
  double total_ = 0;
};

}  // namespace svbrdf::common
