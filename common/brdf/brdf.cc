#include "common/brdf/brdf.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "common/image/float_image.h"

namespace svbrdf::common {

double LobeModel::BinTheta(int k) const {
  const double s = static_cast<double>(k) / (num_bins - 1);
  return theta_max_rad * s * s;
}

double LobeModel::BinCoordinate(double theta_h_rad) const {
  return (num_bins - 1) * std::sqrt(std::max(0.0, theta_h_rad) / theta_max_rad);
}

absl::Status LobeModel::Validate() const {
  if (num_bins < 2) {
    return absl::InvalidArgumentError(absl::StrCat("model.num_bins must be >= 2, got ", num_bins));
  }
  if (!(theta_max_rad > 0 && theta_max_rad <= std::numbers::pi / 2 + 1e-9)) {
    return absl::InvalidArgumentError(
        absl::StrCat("model.theta_max must be in (0, 90] degrees, got ",
                     theta_max_rad * 180 / std::numbers::pi));
  }
  if (fresnel == FresnelModel::kSchlick && !(f0 > 0 && f0 <= 1)) {
    return absl::InvalidArgumentError(absl::StrCat("model.fresnel.f0 must be in (0, 1], got ", f0));
  }
  return absl::OkStatus();
}

absl::Status BasisBrdf::Validate(const LobeModel& model) const {
  for (int c = 0; c < 3; ++c) {
    if (!std::isfinite(diffuse[c]) || diffuse[c] < 0 || diffuse[c] > 1) {
      return absl::InvalidArgumentError(
          absl::StrCat("diffuse[", c, "] must be in [0, 1], got ", diffuse[c]));
    }
  }
  if (static_cast<int>(specular.size()) != model.num_bins) {
    return absl::InvalidArgumentError(absl::StrCat(
        "specular has ", specular.size(), " entries but model.num_bins is ", model.num_bins));
  }
  for (size_t k = 0; k < specular.size(); ++k) {
    for (int c = 0; c < 3; ++c) {
      const double v = specular[k][c];
      if (!std::isfinite(v) || v < 0) {
        return absl::InvalidArgumentError(
            absl::StrCat("specular[", k, "] must be finite and >= 0, got ", v));
      }
      // Relative slack: tables written as text lose the last digits.
      if (k > 0 && v > specular[k - 1][c] * (1 + 1e-6) + 1e-12) {
        return absl::InvalidArgumentError(
            absl::StrCat("specular[", k, "] increases over specular[", k - 1, "] (", v, " > ",
                         specular[k - 1][c], "); the lobe must be non-increasing in theta_h"));
      }
    }
  }
  return absl::OkStatus();
}

absl::Status Materials::Validate() const {
  if (absl::Status s = model.Validate(); !s.ok()) return s;
  if (bases.empty()) return absl::InvalidArgumentError("bases is empty: a model needs >= 1 basis");
  for (size_t b = 0; b < bases.size(); ++b) {
    if (absl::Status s = bases[b].Validate(model); !s.ok()) {
      return absl::Status(s.code(), absl::StrCat("bases[", b, "].", s.message()));
    }
  }
  return absl::OkStatus();
}

std::optional<BrdfAngles> MakeBrdfAngles(const Eigen::Vector3d& normal,
                                         const Eigen::Vector3d& to_light,
                                         const Eigen::Vector3d& to_viewer, double min_cos) {
  BrdfAngles a;
  a.cos_i = normal.dot(to_light);
  a.cos_o = normal.dot(to_viewer);
  if (a.cos_i <= min_cos || a.cos_o <= min_cos) return std::nullopt;
  const Eigen::Vector3d sum = to_light + to_viewer;
  const double norm = sum.norm();
  if (norm < 1e-12) return std::nullopt;
  const Eigen::Vector3d h = sum / norm;
  a.cos_h = std::clamp(normal.dot(h), -1.0, 1.0);
  a.cos_d = std::clamp(to_light.dot(h), 0.0, 1.0);
  a.theta_h = std::acos(a.cos_h);
  return a;
}

Rgb LookupSpecular(const BasisBrdf& basis, const LobeModel& model, double theta_h_rad) {
  if (basis.specular.empty() || theta_h_rad > model.theta_max_rad) return Rgb::Zero();
  const double x = model.BinCoordinate(theta_h_rad);
  const int k = std::min(static_cast<int>(x), model.num_bins - 2);
  const double t = std::clamp(x - k, 0.0, 1.0);
  return (1 - t) * basis.specular[k] + t * basis.specular[k + 1];
}

double Shadowing(const LobeModel& model, const BrdfAngles& a) {
  if (model.shadowing == ShadowingModel::kNone) return 1.0;
  if (a.cos_d <= 0) return 0.0;
  const double g = 2 * a.cos_h / a.cos_d;
  return std::clamp(std::min(g * a.cos_o, g * a.cos_i), 0.0, 1.0);
}

double FresnelRatio(const LobeModel& model, double cos_d) {
  if (model.fresnel == FresnelModel::kNone) return 1.0;
  const double m = 1 - std::clamp(cos_d, 0.0, 1.0);
  const double m5 = m * m * m * m * m;
  return (model.f0 + (1 - model.f0) * m5) / model.f0;
}

Rgb EvalBasis(const BasisBrdf& basis, const LobeModel& model, const BrdfAngles& a) {
  Rgb f = basis.diffuse / std::numbers::pi;
  const Rgb t = LookupSpecular(basis, model, a.theta_h);
  if ((t > 0).any()) {
    f += t * (Shadowing(model, a) * FresnelRatio(model, a.cos_d) / (4 * a.cos_i * a.cos_o));
  }
  return f;
}

Rgb EvalMixture(std::span<const BasisBrdf> bases, const LobeModel& model,
                std::span<const float> weights, const BrdfAngles& a) {
  Rgb f = Rgb::Zero();
  const size_t n = std::min(bases.size(), weights.size());
  for (size_t b = 0; b < n; ++b) {
    if (weights[b] > 0) f += static_cast<double>(weights[b]) * EvalBasis(bases[b], model, a);
  }
  return f;
}

double AnalyticNdf(AnalyticLobe lobe, double alpha, double theta_h_rad) {
  if (theta_h_rad >= std::numbers::pi / 2) return 0.0;
  const double c = std::cos(theta_h_rad);
  const double c2 = c * c;
  const double t2 = (1 - c2) / c2;
  const double a2 = alpha * alpha;
  switch (lobe) {
    case AnalyticLobe::kGgx: {
      const double d = a2 + t2;
      return a2 / (std::numbers::pi * c2 * c2 * d * d);
    }
    case AnalyticLobe::kBeckmann:
      return std::exp(-t2 / a2) / (std::numbers::pi * a2 * c2 * c2);
  }
  return 0.0;
}

std::string AnalyticLobeName(AnalyticLobe lobe) {
  return lobe == AnalyticLobe::kGgx ? "ggx" : "beckmann";
}

std::vector<Rgb> TabulateLobe(AnalyticLobe lobe, double alpha, const Rgb& scale,
                              const LobeModel& model) {
  std::vector<Rgb> table(model.num_bins);
  for (int k = 0; k < model.num_bins; ++k) {
    table[k] = scale * AnalyticNdf(lobe, alpha, model.BinTheta(k));
  }
  // Both distributions fall monotonically in theta_h; clamp rounding so the contract holds.
  for (int k = 1; k < model.num_bins; ++k) table[k] = table[k].min(table[k - 1]);
  return table;
}

LobeSampler::LobeSampler(const BasisBrdf& basis, const LobeModel& model) : model_(model) {
  const int n = model.num_bins;
  bin_weight_.assign(n - 1, 0.0);
  cdf_.assign(n, 0.0);
  if (static_cast<int>(basis.specular.size()) != n) return;
  for (int k = 0; k + 1 < n; ++k) {
    // Mass of [k, k+1) in bin coordinate x: T cos sin dtheta/dx at the midpoint.
    const double x = k + 0.5;
    const double s = x / (n - 1);
    const double theta = model.theta_max_rad * s * s;
    const double dtheta_dx = 2 * model.theta_max_rad * s / (n - 1);
    const double t = Luminance(0.5 * (basis.specular[k] + basis.specular[k + 1]));
    bin_weight_[k] = std::max(0.0, t * std::cos(theta) * std::sin(theta) * dtheta_dx);
    cdf_[k + 1] = cdf_[k] + bin_weight_[k];
  }
  total_ = cdf_[n - 1];
}

double LobeSampler::SampleTheta(double u1, double* pdf_theta) const {
  const double target = u1 * total_;
  const auto it = std::upper_bound(cdf_.begin(), cdf_.end(), target);
  int k = std::clamp(static_cast<int>(it - cdf_.begin()) - 1, 0,
                     static_cast<int>(bin_weight_.size()) - 1);
  while (k + 1 < static_cast<int>(bin_weight_.size()) && bin_weight_[k] <= 0) ++k;
  const double frac = bin_weight_[k] > 0 ? (target - cdf_[k]) / bin_weight_[k] : 0.5;
  const double x = k + std::clamp(frac, 0.0, 1.0 - 1e-12);
  const int n = model_.num_bins;
  const double s = x / (n - 1);
  const double theta = model_.theta_max_rad * s * s;
  const double dtheta_dx = std::max(2 * model_.theta_max_rad * s / (n - 1), 1e-300);
  *pdf_theta = bin_weight_[k] / total_ / dtheta_dx;
  return theta;
}

double LobeSampler::Albedo() const { return 2 * std::numbers::pi * total_; }

double LobeSampler::PdfHalfVector(double theta_h_rad) const {
  if (total_ <= 0 || theta_h_rad > model_.theta_max_rad || theta_h_rad <= 0) return 0.0;
  const int n = model_.num_bins;
  const double x = model_.BinCoordinate(theta_h_rad);
  const int k = std::min(static_cast<int>(x), n - 2);
  const double s = x / (n - 1);
  const double dtheta_dx = 2 * model_.theta_max_rad * s / (n - 1);
  const double pdf_theta = bin_weight_[k] / total_ / dtheta_dx;
  return pdf_theta / (2 * std::numbers::pi * std::sin(theta_h_rad));
}

}  // namespace svbrdf::common
