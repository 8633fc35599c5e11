// Photo ingest (worker/ingest) on one arbitrary file: decoding, EXIF and the size checks must
// reject a bad photo with a reason, never crash. Byte 0 picks the extension the file is named
// with (which decides the reader the pipeline tries first).
#include "common/progress/progress.h"
#include "tests/fuzz/fuzz_support.h"
#include "worker/ingest/ingest.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const std::filesystem::path root = svbrdf::fuzz::ScratchDir("ingest");
  static const char* const kExtensions[] = {".jpg", ".png", ".tif", ".exr", ".webp", ".dng"};
  const std::filesystem::path photos = root / "photos";
  std::error_code ec;
  std::filesystem::remove_all(photos, ec);
  std::filesystem::create_directories(photos, ec);
  svbrdf::fuzz::WriteFile(photos / (std::string("IMG_0001") + kExtensions[data[0] % 6]),
                          std::string_view(reinterpret_cast<const char*>(data + 1), size - 1));
  svbrdf::worker::IngestOptions options;
  options.min_photos = 1;
  svbrdf::common::CancelToken cancel;
  svbrdf::common::Progress progress;
  svbrdf::worker::IngestResult partial;
  (void)svbrdf::worker::RunIngest(options, photos.string(), (root / "images").string(), progress,
                                  cancel, &partial);
  return 0;
}
