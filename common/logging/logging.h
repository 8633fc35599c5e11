// One spdlog logger per component ("render", "synth", "sfm", ...), created on first use.
#pragma once

#include <spdlog/spdlog.h>

#include <memory>
#include <string>
#include <string_view>

namespace svbrdf::common {

// Returns the logger named `component`, writing to stderr. Thread-safe.
std::shared_ptr<spdlog::logger> GetLogger(const std::string& component);

// `text` with control characters escaped (newline as \n, others as \xNN), so that a name or
// message from a client can never forge a log line of its own.
std::string LogSafe(std::string_view text);

// Sets the level of every logger ("trace", "debug", "info", "warn", "error", "off").
void SetLogLevel(const std::string& level);

}  // namespace svbrdf::common
