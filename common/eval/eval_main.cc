// svbrdf-eval: compares a reconstructed native model with ground truth (common/eval/eval.h).
//
//   svbrdf-eval --truth T --result R [--json] [--samples N] [--seed S] [--max-views V] ...
//
// Exit codes: 0 success, 1 the evaluation failed (missing or malformed input, too few matching
// images; the message says which file and what to do), 2 bad command line.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <string>

#include "common/eval/eval.h"

int main(int argc, char** argv) {
  using svbrdf::common::EvalOptions;
  EvalOptions options;
  std::string truth_dir, result_dir;
  bool as_json = false;

  CLI::App app{
      "Compares a reconstructed SVBRDF model with ground truth (both native model directories: "
      "mesh.ply, materials.json, sparse/, flash.json) after a similarity alignment of the "
      "cameras, and prints geometric, material and relighting errors."};
  app.add_option("--truth", truth_dir, "ground-truth model directory")->required();
  app.add_option("--result", result_dir,
                 "result model directory (its split.json, if any, names the held-out photos)")
      ->required();
  app.add_flag("--json", as_json, "print the report as JSON instead of a table");
  app.add_option("--samples", options.samples, "area-uniform surface samples per mesh")
      ->capture_default_str();
  app.add_option("--seed", options.seed, "seed of the surface samples and the renders")
      ->capture_default_str();
  app.add_option("--max-views", options.max_views,
                 "most views rendered for the flash and novel-light PSNRs")
      ->capture_default_str();
  app.add_option("--env-views", options.env_views,
                 "views rendered under the environment map (0 skips env_psnr_db)")
      ->capture_default_str();
  app.add_option("--supersampling", options.supersampling, "S x S samples per pixel")
      ->capture_default_str();
  app.add_option("--env-samples", options.env_samples, "environment-map samples per pixel")
      ->capture_default_str();
  app.add_option("--env-downscale", options.env_downscale,
                 "image downscale factor of the environment renders")
      ->capture_default_str();
  app.add_option("--lobe-theta-max-deg", options.lobe_theta_max_deg,
                 "specular tables are compared over theta_h in [0, this]")
      ->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help prints and exits 0; any other parse error prints CLI11's message and exits 2.
    return app.exit(e) == 0 ? 0 : 2;
  }

  const auto report = svbrdf::common::EvaluateDirectories(truth_dir, result_dir, options);
  if (!report.ok()) {
    std::cerr << "svbrdf-eval: " << report.status().message() << "\n";
    return 1;
  }
  std::cout << (as_json ? svbrdf::common::ReportToJson(*report)
                        : svbrdf::common::ReportToTable(*report));
  return 0;
}
