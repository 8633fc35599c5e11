#include "worker/svbrdf/heldout.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "absl/strings/str_cat.h"
#include "common/render/render.h"
#include "common/status/status_macros.h"

namespace svbrdf::worker {

absl::StatusOr<HeldOutScorer> HeldOutScorer::Create(std::span<const PhotoView> views,
                                                    const std::vector<std::string>& test,
                                                    const PhotoLoader& load, double saturation) {
  std::map<std::string, size_t> index;
  for (size_t k = 0; k < views.size(); ++k) index[views[k].name] = k;
  HeldOutScorer scorer;
  for (const std::string& name : test) {
    const auto it = index.find(name);
    if (it == index.end()) {
      return absl::InvalidArgumentError(absl::StrCat("test photo ", name, " has no view"));
    }
    SVBRDF_ASSIGN_OR_RETURN(common::FloatImage photo, load(it->second));
    const PhotoView& view = views[it->second];
    if (photo.width != view.camera.width || photo.height != view.camera.height ||
        photo.channels != 3) {
      return absl::InvalidArgumentError(absl::StrCat(
          "test photo ", name, " is ", photo.width, "x", photo.height, "x", photo.channels,
          ", its camera ", view.camera.width, "x", view.camera.height, "x3"));
    }
    std::vector<uint8_t> unsaturated(photo.NumPixels());
    for (size_t i = 0; i < unsaturated.size(); ++i) {
      const float* p = &photo.pixels[3 * i];
      unsaturated[i] = !view.clips || std::max({p[0], p[1], p[2]}) < saturation;
    }
    scorer.views_.push_back(view);
    scorer.photos_.push_back(std::move(photo));
    scorer.unsaturated_.push_back(std::move(unsaturated));
  }
  return scorer;
}

namespace {

// Pixels fully covered whose 4 neighbours are too: one pixel in from the silhouette, where the
// photo mixes in the background.
std::vector<uint8_t> Interior(const common::FloatImage& coverage) {
  const int w = coverage.width, h = coverage.height;
  std::vector<uint8_t> inside(coverage.NumPixels(), 0);
  const auto full = [&](int x, int y) {
    return x >= 0 && y >= 0 && x < w && y < h && coverage.at(x, y, 0) >= 1.0f;
  };
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      inside[static_cast<size_t>(y) * w + x] =
          full(x, y) && full(x - 1, y) && full(x + 1, y) && full(x, y - 1) && full(x, y + 1);
    }
  }
  return inside;
}

}  // namespace

absl::StatusOr<RenderedHeldOut> HeldOutScorer::Score(const SvbrdfResult& fit,
                                                     const common::CancelToken& cancel) {
  RenderedHeldOut scored;
  if (photos_.empty()) return scored;
  SVBRDF_ASSIGN_OR_RETURN(
      std::unique_ptr<common::Renderer> renderer,
      common::Renderer::Create(MeshWithWeights(fit.mesh, fit.weights), fit.materials));
  common::Flash flash = fit.flash;
  flash.intensity *= fit.radiance_scale;
  common::RenderOptions options;
  options.supersampling = 2;  // the pixel's area, as the photo integrates it
  options.ambient = fit.ambient.cast<double>().array() * flash.intensity;  // as photographed
  const bool first = compared_.empty();
  std::vector<std::vector<uint8_t>> fixed;  // the first call's pixels, kept once all are scored
  double sum_sq = 0, blank_sq = 0;
  for (size_t k = 0; k < photos_.size(); ++k) {
    SVBRDF_RETURN_IF_ERROR(cancel.Check("svbrdf: held-out renders"));
    const PhotoView& view = views_[k];
    const common::RenderOutput out = renderer->RenderPointLight(
        view.camera, view.cam_from_world, common::FlashLight(flash, view.cam_from_world), options);
    if (first) {
      fixed.push_back(Interior(out.coverage));
      for (size_t i = 0; i < fixed.back().size(); ++i) fixed.back()[i] &= unsaturated_[k][i];
    }
    const std::vector<uint8_t>& compared = first ? fixed[k] : compared_[k];
    const std::vector<float>& photo = photos_[k].pixels;
    for (size_t i = 0; i < compared.size(); ++i) {
      if (!compared[i]) continue;
      ++scored.pixels;
      for (int c = 0; c < 3; ++c) {
        const double d = view.exposure_scale * out.radiance.pixels[3 * i + c] - photo[3 * i + c];
        sum_sq += d * d;
        blank_sq += static_cast<double>(photo[3 * i + c]) * photo[3 * i + c];
      }
    }
  }
  if (first) compared_ = std::move(fixed);
  if (scored.pixels > 0) {
    scored.rmse = std::sqrt(sum_sq / (3.0 * scored.pixels));
    scored.blank_rmse = std::sqrt(blank_sq / (3.0 * scored.pixels));
  }
  return scored;
}

}  // namespace svbrdf::worker
