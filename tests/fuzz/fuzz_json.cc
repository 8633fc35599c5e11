// The JSON files people and the pipeline hand us: materials.json and flash.json
// (common/formats/native_model.h) and the simulator's scene files (tests/synth/scene.h). Byte 0
// picks the reader; the rest is the file.
#include "common/formats/native_model.h"
#include "tests/fuzz/fuzz_support.h"
#include "tests/synth/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const std::filesystem::path dir = svbrdf::fuzz::ScratchDir("json");
  const std::string_view text(reinterpret_cast<const char*>(data + 1), size - 1);
  switch (data[0] % 3) {
    case 0: {
      svbrdf::fuzz::WriteFile(dir / "materials.json", text);
      std::vector<std::string> names;
      (void)svbrdf::common::ReadMaterialsJson((dir / "materials.json").string(), &names);
      break;
    }
    case 1:
      svbrdf::fuzz::WriteFile(dir / "flash.json", text);
      (void)svbrdf::common::ReadFlashJson((dir / "flash.json").string());
      break;
    default: {
      absl::StatusOr<svbrdf::synth::SceneSpec> scene =
          svbrdf::synth::ParseScene(std::string(text), "fuzz.json", dir.string());
      if (scene.ok()) (void)svbrdf::synth::ValidateScene(*scene);
      break;
    }
  }
  return 0;
}
