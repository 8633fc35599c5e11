// svbrdf-synth: the capture simulator. Writes DIR/photos/*.jpg and DIR/truth/ (a native model).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>

#include "absl/strings/str_join.h"
#include "common/logging/logging.h"
#include "tests/synth/synth.h"

int main(int argc, char** argv) {
  using namespace svbrdf;
  CLI::App app{
      "svbrdf-synth: simulate a hand-held flash capture of a known object.\n"
      "Writes OUT/photos/IMG_####.jpg (8-bit sRGB JPEG with EXIF), OUT/truth/ (native model:\n"
      "mesh.ply, materials.json, sparse/, flash.json) and OUT/scene.json (the resolved scene).\n"
      "Scene file format: tests/synth/README.md."};
  std::string scene_path, preset, out_dir, log_level = "info";
  int seed = -1, photos = -1;
  bool print_scene = false;
  auto* scene_opt =
      app.add_option("--scene", scene_path, "scene.json describing shape, materials, capture");
  auto* preset_opt = app.add_option("--preset", preset,
                                    "built-in scene: " + absl::StrJoin(synth::PresetNames(), ", "));
  scene_opt->excludes(preset_opt);
  app.add_option("--out", out_dir, "output directory (created)");
  app.add_option("--seed", seed, "override the scene's random seed (same seed, same capture)");
  app.add_option("--photos", photos, "override the number of photos");
  app.add_flag("--print-scene", print_scene, "print the resolved scene as JSON and exit");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error");
  CLI11_PARSE(app, argc, argv);
  common::SetLogLevel(log_level);

  if (scene_path.empty() && preset.empty()) {
    std::cerr << "svbrdf-synth: give --scene FILE or --preset NAME (see --help)\n";
    return 2;
  }
  absl::StatusOr<synth::SceneSpec> scene =
      scene_path.empty() ? synth::PresetScene(preset) : synth::ReadSceneFile(scene_path);
  if (!scene.ok()) {
    std::cerr << "svbrdf-synth: " << scene.status().message() << "\n";
    return 2;
  }
  if (seed >= 0) scene->seed = static_cast<unsigned>(seed);
  if (photos > 0) scene->capture.photos = photos;
  if (absl::Status s = synth::ValidateScene(*scene); !s.ok()) {
    std::cerr << "svbrdf-synth: " << s.message() << "\n";
    return 2;
  }
  if (print_scene) {
    std::cout << synth::SceneToJson(*scene);
    return 0;
  }
  if (out_dir.empty()) {
    std::cerr << "svbrdf-synth: give --out DIR\n";
    return 2;
  }
  const bool tty = isatty(fileno(stderr));
  auto summary = synth::Synthesize(*scene, out_dir, [&](int done, int total) {
    if (tty) {
      std::fprintf(stderr, "\r[%d/%d] photos rendered", done, total);
      if (done == total) std::fprintf(stderr, "\n");
    } else {
      std::fprintf(stderr, "[%d/%d] photos rendered\n", done, total);
    }
  });
  if (!summary.ok()) {
    std::cerr << "svbrdf-synth: " << summary.status().message() << "\n";
    return 1;
  }
  std::cout << "photos: " << summary->photos << "\nrender_seconds: " << summary->render_seconds
            << "\ntriangles: " << summary->triangles << "\nout: " << out_dir << "\n";
  return 0;
}
