// The held-out error as the method defines it: the test photos against the fitted model rendered
// from their cameras under the flash, pixel by pixel. The fit's own held-out RMSE is taken over
// the samples of its mesh's vertices, and each geometry round's mesh has other vertices, other
// visibility and another sample count, so those figures cannot rank the rounds (they can fall
// while the rendered error rises; figures: docs/ACCURACY.md). Here every model is scored on one
// fixed set of pixels: those the first model scored covers fully (one pixel in from its
// silhouette) and the photo does not saturate, so a mesh that shrinks is charged for what it no
// longer covers.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/image/float_image.h"
#include "common/mesh/mesh.h"
#include "common/progress/progress.h"
#include "worker/svbrdf/observations.h"
#include "worker/svbrdf/svbrdf_stage.h"

namespace svbrdf::worker {

struct RenderedHeldOut {
  double rmse = 0;    // linear photo values, over the fixed pixels and 3 channels
  size_t pixels = 0;  // pixels compared (the same for every model scored)
  // A black render's RMSE over the same pixels (the photos' own RMS): a model that does not
  // score below it explains nothing.
  double blank_rmse = 0;
};

class HeldOutScorer {
 public:
  // The photos named in `test` among `views`, loaded once. Fails when one is missing or cannot be
  // loaded; an empty `test` gives a scorer with nothing to compare (Empty()).
  static absl::StatusOr<HeldOutScorer> Create(std::span<const PhotoView> views,
                                              const std::vector<std::string>& test,
                                              const PhotoLoader& load, double saturation);
  bool Empty() const { return photos_.empty(); }

  // Renders `fit` (its weights, normals, bases and flash times its radiance_scale, times each
  // photo's exposure) for every test photo. The first call fixes the pixels compared.
  absl::StatusOr<RenderedHeldOut> Score(const SvbrdfResult& fit, const common::CancelToken& cancel);

 private:
  std::vector<PhotoView> views_;
  std::vector<common::FloatImage> photos_;
  std::vector<std::vector<uint8_t>> unsaturated_;  // per photo and pixel
  std::vector<std::vector<uint8_t>> compared_;     // empty until the first Score
};

}  // namespace svbrdf::worker
