#include "common/logging/logging.h"

#include <spdlog/sinks/stdout_color_sinks.h>

#include <mutex>

namespace svbrdf::common {

std::shared_ptr<spdlog::logger> GetLogger(const std::string& component) {
  static std::mutex mutex;
  std::lock_guard<std::mutex> lock(mutex);
  if (auto existing = spdlog::get(component)) return existing;
  auto logger = spdlog::stderr_color_mt(component);
  logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ [%n] %v");
  return logger;
}

void SetLogLevel(const std::string& level) { spdlog::set_level(spdlog::level::from_str(level)); }

}  // namespace svbrdf::common
