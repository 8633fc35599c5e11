// PLY reader (common/mesh/ply.h) on arbitrary bytes: it must return a status, never crash, hang
// or read out of bounds, and a mesh it accepts must have its triangles' indices in range.
#include <cstdlib>

#include "common/mesh/ply.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::filesystem::path dir = svbrdf::fuzz::ScratchDir("ply");
  const std::string path = (dir / "input.ply").string();
  svbrdf::fuzz::WriteFile(path, std::string_view(reinterpret_cast<const char*>(data), size));
  for (int dropping = 0; dropping < 2; ++dropping) {
    int dropped = 0;
    absl::StatusOr<svbrdf::common::Mesh> mesh =
        dropping ? svbrdf::common::ReadPlyDroppingNonFinite(path, &dropped)
                 : svbrdf::common::ReadPly(path);
    if (!mesh.ok()) continue;
    const auto n = static_cast<int64_t>(mesh->NumVertices());
    for (const auto& triangle : mesh->triangles) {
      for (int k = 0; k < 3; ++k) {
        if (triangle[k] < 0 || triangle[k] >= n) std::abort();  // the reader let a bad index by
      }
    }
  }
  return 0;
}
