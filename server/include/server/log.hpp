// server/log.hpp — structured log lines on stderr, logfmt style (written through spdlog):
//   ts=2024-01-01T12:00:00.123Z level=info event=session_open session=3 peer="127.0.0.1:5555"
// One line per event, written atomically (a mutex), so lines from the loop
// and the render thread never interleave. Thread-safe.
#pragma once

#include <initializer_list>
#include <string>
#include <utility>

namespace server {

enum class LogLevel { Debug, Info, Warn, Error };

struct LogField {
  const char* key;
  std::string value;
  LogField(const char* k, std::string v) : key(k), value(std::move(v)) {}
  LogField(const char* k, const char* v) : key(k), value(v) {}
  template <class T>
  LogField(const char* k, T v) : key(k), value(std::to_string(v)) {}
};

void log_event(LogLevel level, const char* event, std::initializer_list<LogField> fields = {});
// Lines below this level are dropped (default Info; SSDFD_LOG=debug lowers it).
void set_log_level(LogLevel level);

}  // namespace server
