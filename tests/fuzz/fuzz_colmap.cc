// COLMAP model readers (common/formats/colmap_model.h), text and binary, on arbitrary bytes. The
// input is cut into cameras / images / points3D at each "\n@@@\n"; byte 0 picks text or binary.
// A model the reader accepts must pass its own Validate().
#include <cstdio>
#include <cstdlib>

#include "common/formats/colmap_model.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const std::filesystem::path dir = svbrdf::fuzz::ScratchDir("colmap");
  const bool binary = data[0] & 1;
  const std::vector<std::string_view> parts = svbrdf::fuzz::Split(data + 1, size - 1, "\n@@@\n", 3);
  const char* const names[2][3] = {{"cameras.txt", "images.txt", "points3D.txt"},
                                   {"cameras.bin", "images.bin", "points3D.bin"}};
  std::error_code ec;
  for (const auto* set : names) {
    for (int i = 0; i < 3; ++i) std::filesystem::remove(dir / set[i], ec);
  }
  for (int i = 0; i < 3; ++i) svbrdf::fuzz::WriteFile(dir / names[binary][i], parts[i]);
  absl::StatusOr<svbrdf::common::SparseModel> model =
      binary ? svbrdf::common::ReadColmapBinary(dir.string())
             : svbrdf::common::ReadColmapText(dir.string());
  if (model.ok()) {
    if (absl::Status valid = model->Validate(); !valid.ok()) {
      std::fprintf(stderr, "accepted an inconsistent model: %s\n", valid.ToString().c_str());
      std::abort();
    }
  }
  return 0;
}
