// Structured (logfmt) log lines on stderr through spdlog; see log.hpp.
// spdlog does the timestamp (UTC, milliseconds), the level filter and the
// locked, flushed write of each whole line; this file does the logfmt
// fields. The level names are ours ("warn", not spdlog's "warning").
#include <server/log.hpp>

#include <spdlog/logger.h>
#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/stdout_sinks.h>

#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

namespace server {

namespace {

spdlog::level::level_enum to_spdlog(LogLevel l) {
  switch (l) {
    case LogLevel::Debug: return spdlog::level::debug;
    case LogLevel::Info: return spdlog::level::info;
    case LogLevel::Warn: return spdlog::level::warn;
    case LogLevel::Error: return spdlog::level::err;
  }
  return spdlog::level::info;
}

// "%*" in the pattern: debug | info | warn | error.
class LevelName final : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&, spdlog::memory_buf_t& dest) override {
    const char* n = "info";
    switch (msg.level) {
      case spdlog::level::trace:
      case spdlog::level::debug: n = "debug"; break;
      case spdlog::level::warn: n = "warn"; break;
      case spdlog::level::err:
      case spdlog::level::critical: n = "error"; break;
      default: break;
    }
    dest.append(n, n + std::strlen(n));
  }
  std::unique_ptr<custom_flag_formatter> clone() const override { return std::make_unique<LevelName>(); }
};

// Not in spdlog's registry: a program embedding the server keeps its own
// default logger.
spdlog::logger& logger() {
  static const std::shared_ptr<spdlog::logger> l = [] {
    auto sink = std::make_shared<spdlog::sinks::stderr_sink_mt>();  // fwrite + fflush per line, under a mutex
    auto lg = std::make_shared<spdlog::logger>("ssdfd", std::move(sink));
    auto f = std::make_unique<spdlog::pattern_formatter>(spdlog::pattern_time_type::utc);
    f->add_flag<LevelName>('*').set_pattern("ts=%Y-%m-%dT%H:%M:%S.%eZ level=%* event=%v");
    lg->set_formatter(std::move(f));
    const char* e = std::getenv("SSDFD_LOG");
    LogLevel level = LogLevel::Info;
    if (e && std::strcmp(e, "debug") == 0) level = LogLevel::Debug;
    if (e && std::strcmp(e, "warn") == 0) level = LogLevel::Warn;
    lg->set_level(to_spdlog(level));
    return lg;
  }();
  return *l;
}

// Quotes values with spaces, quotes or '=' (logfmt); escapes quotes and newlines.
void append_value(std::string& out, const std::string& v) {
  bool quote = v.empty();
  for (char c : v)
    if (c == ' ' || c == '"' || c == '=' || c == '\n' || c == '\\' || c == '\t') quote = true;
  if (!quote) {
    out += v;
    return;
  }
  out += '"';
  for (char c : v) {
    if (c == '"' || c == '\\') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  out += '"';
}
}  // namespace

void set_log_level(LogLevel level) { logger().set_level(to_spdlog(level)); }

void log_event(LogLevel level, const char* event, std::initializer_list<LogField> fields) {
  spdlog::logger& lg = logger();
  const spdlog::level::level_enum l = to_spdlog(level);
  if (!lg.should_log(l)) return;
  std::string line = event;
  for (const LogField& f : fields) {
    line += ' ';
    line += f.key;
    line += '=';
    append_value(line, f.value);
  }
  lg.log(l, spdlog::string_view_t(line));
}

}  // namespace server
