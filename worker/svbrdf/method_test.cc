#include "worker/svbrdf/method.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include "common/shapes/shapes.h"

namespace svbrdf::worker {
namespace {

// Scripted fits: each is named by its one "training photo" ("r0", "r1", ... and "r1p" for the
// polish of r1) and scored from a table, so the rules are seen apart from any fitting.
struct Script {
  std::map<std::string, double> scores;
  std::map<int, absl::Status> refine_fails;  // round -> the error its refine returns
  absl::Status polish_fails = absl::OkStatus();
  bool polish = true;
  std::vector<std::string> refined_from;  // the fit each refine started from
};

SvbrdfResult Named(const std::string& name) {
  SvbrdfResult fit;
  fit.train = {name};
  return fit;
}

std::string NameOf(const SvbrdfResult& fit) { return fit.train.empty() ? "" : fit.train[0]; }

MethodSteps StepsOf(Script* script) {
  MethodSteps steps;
  steps.first_fit = [](const common::Progress& p) -> absl::StatusOr<SvbrdfResult> {
    p.Report(common::Stage::kSvbrdf, 0.5, "fitting");
    SvbrdfResult fit = Named("r0");
    fit.bases_trials = {{1, 0.2}, {2, 0.1}};
    return fit;
  };
  steps.refine = [script](const SvbrdfResult& previous, int round,
                          const common::Progress& p) -> absl::StatusOr<SvbrdfResult> {
    script->refined_from.push_back(NameOf(previous));
    p.Report(common::Stage::kMvs, 0.3, "Poisson");  // a sub-step under another name
    if (auto it = script->refine_fails.find(round); it != script->refine_fails.end()) {
      return it->second;
    }
    return Named("r" + std::to_string(round));
  };
  if (script->polish) {
    steps.polish = [script](const SvbrdfResult& fit,
                            const common::Progress&) -> absl::StatusOr<SvbrdfResult> {
      if (!script->polish_fails.ok()) return script->polish_fails;
      return Named(NameOf(fit) + "p");
    };
  }
  steps.score = [script](const SvbrdfResult& fit,
                         const common::Progress& p) -> absl::StatusOr<double> {
    p.Report(common::Stage::kSvbrdf, 1.0, "scored");
    const auto it = script->scores.find(NameOf(fit));
    if (it == script->scores.end()) return absl::InternalError("unscripted fit " + NameOf(fit));
    return it->second;
  };
  return steps;
}

std::vector<bool> Kept(const MethodResult& result) {
  std::vector<bool> kept;
  for (const GeometryRound& r : result.rounds) kept.push_back(r.kept);
  return kept;
}

TEST(RunGeometryRoundsTest, KeepsRoundsWhileTheHeldOutPhotosComeCloser) {
  Script script;
  script.polish = false;
  script.scores = {{"r0", 0.10}, {"r1", 0.09}, {"r2", 0.085}, {"r3", 0.086}};
  auto result = RunGeometryRounds(5, StepsOf(&script), {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(NameOf(result->fit), "r2");  // the last round that came closer
  EXPECT_EQ(Kept(*result), (std::vector<bool>{true, true, true, false}));  // r3 ended the rounds
  EXPECT_EQ(script.refined_from, (std::vector<std::string>{"r0", "r1", "r2"}));
  EXPECT_DOUBLE_EQ(result->rounds[3].rendered, 0.086);
  EXPECT_FALSE(result->polished);
  EXPECT_EQ(result->bases_trials.size(), 2u);  // the first fit's
  EXPECT_TRUE(result->warnings.empty());
}

TEST(RunGeometryRoundsTest, AnEqualScoreIsNotCloser) {
  Script script;
  script.polish = false;
  script.scores = {{"r0", 0.10}, {"r1", 0.10}};
  auto result = RunGeometryRounds(3, StepsOf(&script), {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(NameOf(result->fit), "r0");
  EXPECT_EQ(Kept(*result), (std::vector<bool>{true, false}));
}

// A fit is judged by its polish when that is closer, and written so; the next round still goes
// on from the unpolished fit.
TEST(RunGeometryRoundsTest, ThePolishIsJudgedAndWrittenButRoundsGoOnUnpolished) {
  Script script;
  script.scores = {{"r0", 0.10},   {"r0p", 0.095}, {"r1", 0.092},
                   {"r1p", 0.093}, {"r2", 0.094},  {"r2p", 0.0935}};
  auto result = RunGeometryRounds(4, StepsOf(&script), {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(script.refined_from, (std::vector<std::string>{"r0", "r1"}));
  EXPECT_EQ(NameOf(result->fit), "r1");  // its polish rendered farther
  EXPECT_FALSE(result->polished);
  ASSERT_EQ(result->rounds.size(), 3u);
  EXPECT_TRUE(result->rounds[0].polished);
  EXPECT_DOUBLE_EQ(result->rounds[0].rendered, 0.095);
  EXPECT_DOUBLE_EQ(result->rounds[0].rendered_unpolished, 0.10);
  EXPECT_FALSE(result->rounds[1].polished);
  // r2's polish (0.0935) is not closer than r1 (0.092): the rounds end there.
  EXPECT_EQ(Kept(*result), (std::vector<bool>{true, true, false}));
}

TEST(RunGeometryRoundsTest, TheOutputIsThePolishWhenItWins) {
  Script script;
  script.scores = {{"r0", 0.10}, {"r0p", 0.095}, {"r1", 0.097}, {"r1p", 0.096}};
  auto result = RunGeometryRounds(1, StepsOf(&script), {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(NameOf(result->fit), "r0p");
  EXPECT_TRUE(result->polished);
  EXPECT_EQ(Kept(*result), (std::vector<bool>{true, false}));
}

// A first fit no closer to the held-out photos than a black image fails the stage, whatever the
// rounds might do (a reversed Poisson surface renders black and would "win").
TEST(RunGeometryRoundsTest, AFitNoBetterThanBlackFailsTheStage) {
  Script script;
  script.polish = false;
  script.scores = {{"r0", 0.195}, {"r1", 0.122}};
  MethodSteps steps = StepsOf(&script);
  steps.blank_score = [] { return 0.122; };
  auto result = RunGeometryRounds(3, steps, {});
  EXPECT_EQ(result.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(result.status().message().find("no closer than a black image"), std::string::npos)
      << result.status();
  EXPECT_TRUE(script.refined_from.empty());  // no round ran
  // Below the floor the rounds go on as usual, and the result carries both figures: round 1
  // (0.122) is closer than the first fit and is the output.
  steps.blank_score = [] { return 0.5; };
  auto below = RunGeometryRounds(1, steps, {});
  ASSERT_TRUE(below.ok()) << below.status();
  EXPECT_EQ(below->heldout_rmse, 0.122);
  EXPECT_EQ(below->heldout_black_rmse, 0.5);
}

TEST(RunGeometryRoundsTest, AFailedRoundKeepsThePreviousFitWithAWarning) {
  Script script;
  script.polish = false;
  script.scores = {{"r0", 0.10}, {"r1", 0.09}};
  script.refine_fails[2] = absl::InternalError("Poisson gave no surface");
  auto result = RunGeometryRounds(5, StepsOf(&script), {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(NameOf(result->fit), "r1");
  EXPECT_EQ(result->rounds.size(), 2u);
  ASSERT_EQ(result->warnings.size(), 1u);
  EXPECT_NE(result->warnings[0].find("round 2 failed"), std::string::npos) << result->warnings[0];
  EXPECT_NE(result->warnings[0].find("Poisson gave no surface"), std::string::npos);
}

TEST(RunGeometryRoundsTest, AFailedPolishWarnsAndTheFitIsJudgedAsItIs) {
  Script script;
  script.scores = {{"r0", 0.10}};
  script.polish_fails = absl::InternalError("no samples");
  auto result = RunGeometryRounds(0, StepsOf(&script), {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(NameOf(result->fit), "r0");
  ASSERT_EQ(result->warnings.size(), 1u);
  EXPECT_NE(result->warnings[0].find("polish failed"), std::string::npos);
}

TEST(RunGeometryRoundsTest, CancellationAndScoringErrorsAreReturned) {
  Script cancelled;
  cancelled.polish = false;
  cancelled.scores = {{"r0", 0.10}};
  cancelled.refine_fails[1] = absl::CancelledError("svbrdf cancelled");
  auto result = RunGeometryRounds(2, StepsOf(&cancelled), {});
  EXPECT_EQ(result.status().code(), absl::StatusCode::kCancelled);

  Script polish_cancelled;
  polish_cancelled.scores = {{"r0", 0.10}};
  polish_cancelled.polish_fails = absl::CancelledError("svbrdf cancelled");
  EXPECT_EQ(RunGeometryRounds(0, StepsOf(&polish_cancelled), {}).status().code(),
            absl::StatusCode::kCancelled);

  Script unscored;  // a scoring error is not a failed round: it fails the stage
  unscored.polish = false;
  unscored.scores = {{"r0", 0.10}};
  EXPECT_EQ(RunGeometryRounds(1, StepsOf(&unscored), {}).status().code(),
            absl::StatusCode::kInternal);
}

// Progress: every event is the svbrdf stage's (the Poisson step's too), its fraction never
// goes back, and it ends at 1 however many rounds were kept.
TEST(RunGeometryRoundsTest, ProgressIsTheStagesAndOnlyMovesForward) {
  Script script;
  script.scores = {{"r0", 0.10}, {"r0p", 0.2}, {"r1", 0.09},
                   {"r1p", 0.2}, {"r2", 0.1},  {"r2p", 0.2}};
  std::vector<common::ProgressEvent> events;
  common::Progress progress([&](const common::ProgressEvent& e) { events.push_back(e); });
  auto result = RunGeometryRounds(5, StepsOf(&script), progress);
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_FALSE(events.empty());
  double last = 0;
  for (const common::ProgressEvent& e : events) {
    EXPECT_EQ(e.stage, common::Stage::kSvbrdf) << e.message;
    EXPECT_GE(e.fraction, last) << e.message;
    last = e.fraction;
  }
  EXPECT_DOUBLE_EQ(events.back().fraction, 1.0);
  bool round_named = false;
  for (const common::ProgressEvent& e : events) round_named |= e.message == "round 2/5: Poisson";
  EXPECT_TRUE(round_named);
}

// A sphere of radius 0.1 seen from 0.4 m by a 1000-px focal length: a pixel is 0.4 mm at its
// median depth, so 1.5-px edges would need ~0.4e6 vertices on its 0.126 m^2. With 20000 allowed
// (edges of 2.7 mm) the photos work at about a fifth of their size, and with 1e8 at their own.
TEST(WorkingScaleTest, ShrinksThePhotosToWhatTheVertexBudgetResolves) {
  const common::Mesh sphere = common::MakeIcosphere(0.1, 3);
  std::vector<PhotoView> views(4);
  for (size_t k = 0; k < views.size(); ++k) {
    views[k].camera = common::Camera::Pinhole(1, 4000, 3000, 1000);
    const double a = 2 * std::numbers::pi * k / views.size();
    views[k].cam_from_world =
        common::LookAt({0.4 * std::cos(a), 0.4 * std::sin(a), 0}, {0, 0, 0}, {0, 0, 1});
  }
  SvbrdfOptions options;
  options.max_vertices = 20000;
  const double metres_per_px = TypicalEdgeLength(sphere, views, 1.0);
  const double budget_edge =
      std::sqrt(2 * common::SurfaceArea(sphere) / (std::sqrt(3.0) * options.max_vertices));
  const double scale = WorkingScale(options, sphere, views);
  std::printf("metres per px %.3g, budget edge %.3g: working scale %.3f\n", metres_per_px,
              budget_edge, scale);
  EXPECT_NEAR(scale, 1.5 * metres_per_px / budget_edge, 1e-9);
  EXPECT_GT(scale, 0.1);
  EXPECT_LT(scale, 0.35);
  options.max_vertices = 100000000;
  EXPECT_EQ(WorkingScale(options, sphere, views), 1.0);
  options.max_vertices = 0;  // the mesh as given: no budget to follow
  EXPECT_EQ(WorkingScale(options, sphere, views), 1.0);
}

// At half size a photo's pixels are the means of 2x2 blocks, a block holding a saturated pixel
// is saturated, and the camera is the resized one.
TEST(AtScaleTest, AveragesThePhotoAndKeepsItsClippedPixelsClipped) {
  std::vector<PhotoView> views(1);
  views[0].camera = common::Camera::Pinhole(1, 8, 6, 10);
  const PhotoLoader load = [](size_t) -> absl::StatusOr<common::FloatImage> {
    common::FloatImage image = common::FloatImage::Filled(8, 6, 3);
    for (int y = 0; y < 6; ++y) {
      for (int x = 0; x < 8; ++x) {
        for (int c = 0; c < 3; ++c) image.pixels[3 * (y * 8 + x) + c] = 0.1f * (x % 2) + 0.05f * c;
      }
    }
    image.pixels[3 * (2 * 8 + 5) + 1] = 1.0f;  // pixel (5, 2) clipped in green
    return image;
  };
  const ScaledPhotos half = AtScale(views, load, 0.5, 0.98);
  ASSERT_EQ(half.views.size(), 1u);
  EXPECT_EQ(half.views[0].camera.width, 4);
  EXPECT_EQ(half.views[0].camera.height, 3);
  EXPECT_NEAR(half.views[0].camera.FocalLength(), 5, 1e-12);
  auto image = half.load(0);
  ASSERT_TRUE(image.ok()) << image.status();
  ASSERT_EQ(image->width, 4);
  ASSERT_EQ(image->height, 3);
  for (int y = 0; y < 3; ++y) {
    for (int x = 0; x < 4; ++x) {
      const bool clipped = x == 2 && y == 1;  // the block of (5, 2)
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(image->pixels[3 * (y * 4 + x) + c], clipped ? 1.0 : 0.05 + 0.05 * c, 1e-6)
            << x << " " << y << " " << c;
      }
    }
  }
}

}  // namespace
}  // namespace svbrdf::worker
