// One spdlog logger per component ("render", "synth", "sfm", ...), created on first use.
#pragma once

#include <spdlog/spdlog.h>

#include <memory>
#include <string>

namespace svbrdf::common {

// Returns the logger named `component`, writing to stderr. Thread-safe.
std::shared_ptr<spdlog::logger> GetLogger(const std::string& component);

// Sets the level of every logger ("trace", "debug", "info", "warn", "error", "off").
void SetLogLevel(const std::string& level);

}  // namespace svbrdf::common
