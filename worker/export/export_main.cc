// svbrdf-export: writes model.glb, obj/ and renders/ for a native model directory
// (worker/export/export.h).
//
//   svbrdf-export --model DIR --out DIR [--photos DIR --split split.json] [--atlas-size N] ...
//
// Prints the export summary (JSON) on stdout. Exit codes: 0 success, 1 the export failed (the
// message names the file or option and what to do), 2 bad command line.
#include <CLI/CLI.hpp>
#include <fstream>
#include <iostream>
#include <string>

#include "common/formats/native_model.h"
#include "common/logging/logging.h"
#include "worker/export/export.h"

int main(int argc, char** argv) {
  using svbrdf::worker::ExportOptions;
  ExportOptions options;
  std::string model_dir, out_dir, photos_dir, split_path, up = "photos";
  bool no_glb = false, no_obj = false, no_renders = false;

  CLI::App app{
      "Exports a native SVBRDF model (mesh.ply with weights and shading normals, materials.json, "
      "sparse/, flash.json) as glTF 2.0 (model.glb), OBJ (obj/) and relit renders (renders/): "
      "held-out photo | render | difference panels, an orbiting point light and a sky."};
  app.add_option("--model", model_dir, "native model directory (e.g. OUT/result)")->required();
  app.add_option("--out", out_dir, "output directory (may be the model directory)")->required();
  app.add_option("--photos", photos_dir, "photo folder, for the held-out comparisons");
  app.add_option("--split", split_path,
                 "split.json whose \"test\" photos get comparisons (default: MODEL/split.json "
                 "when --photos is given)");
  app.add_option("--atlas-size", options.atlas.size_px, "texture atlas side, texels")
      ->capture_default_str();
  app.add_option("--gutter", options.atlas.gutter_px, "empty texels around each chart")
      ->capture_default_str();
  app.add_option("--render-width", options.renders.max_width_px, "widest render, pixels")
      ->capture_default_str();
  app.add_option("--supersampling", options.renders.supersampling, "S x S samples per pixel")
      ->capture_default_str();
  app.add_option("--light-frames", options.renders.light_frames, "orbiting point light frames")
      ->capture_default_str();
  app.add_option("--env-samples", options.renders.env_samples,
                 "sky render samples per pixel (0: no sky render)")
      ->capture_default_str();
  app.add_option("--diff-scale", options.renders.diff_scale, "difference panel gain")
      ->capture_default_str();
  app.add_option("--up", up, "the model's up, mapped to glTF +Y: photos (the cameras' up), z or y")
      ->check(CLI::IsMember({"photos", "z", "y"}))
      ->capture_default_str();
  app.add_flag("--no-glb", no_glb, "skip model.glb");
  app.add_flag("--no-obj", no_obj, "skip obj/");
  app.add_flag("--no-renders", no_renders, "skip renders/");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  options.write_glb = !no_glb;
  options.write_obj = !no_obj;
  options.write_renders = !no_renders;
  options.up_axis = up == "y"   ? svbrdf::worker::UpAxis::kY
                    : up == "z" ? svbrdf::worker::UpAxis::kZ
                                : svbrdf::worker::UpAxis::kPhotos;
  auto log = svbrdf::common::GetLogger("export");

  const auto model = svbrdf::common::ReadNativeModel(model_dir);
  if (!model.ok()) {
    std::cerr << "svbrdf-export: " << model.status().message() << "\n";
    return 1;
  }
  svbrdf::worker::HeldOutPhotos photos;
  photos.photos_dir = photos_dir;
  if (split_path.empty() && !photos_dir.empty()) {
    const std::string candidate = model_dir + "/split.json";
    if (std::ifstream(candidate)) split_path = candidate;
  }
  if (!split_path.empty()) {
    auto test = svbrdf::worker::ReadSplitTest(split_path);
    if (!test.ok()) {
      std::cerr << "svbrdf-export: " << test.status().message() << "\n";
      return 1;
    }
    photos.test = *std::move(test);
  }
  const svbrdf::common::Progress progress([&log](const svbrdf::common::ProgressEvent& e) {
    log->info("{} {:.0f}% {}", svbrdf::common::StageName(e.stage), 100 * e.fraction, e.message);
  });
  svbrdf::common::CancelToken cancel;
  const auto summary =
      svbrdf::worker::ExportModel(options, *model, photos, out_dir, progress, cancel);
  if (!summary.ok()) {
    std::cerr << "svbrdf-export: " << summary.status().message() << "\n";
    return 1;
  }
  for (const std::string& w : summary->warnings) log->warn("{}", w);
  std::cout << svbrdf::worker::ExportSummaryJson(*summary) << "\n";
  return 0;
}
