#pragma once
// JSON log lines on stdout, one object per line:
//   {"ts":"2024-01-01T00:00:00.000000Z","level":"info","msg":"request",...}
// Keys and values are escaped here, so a line is always valid JSON whatever a
// client sent. Callers never pass tokens or the Authorization header.

#include <cstdint>
#include <string>
#include <string_view>

#include "api/json_util.h"

namespace oltsm::server {

// Installs the JSON stdout logger as spdlog's default; flushes every line so
// that scripts reading the output see it at once. Call once, before logging.
void InitLogging();

// Keys and values go through api::AppendJsonString: valid JSON for any
// bytes, UTF-8 kept.
using api::AppendJsonString;

// Builds one log line field by field; the line is written by Info()/Warn()/...
// Not thread-safe (a value); writing is.
class LogLine {
 public:
  explicit LogLine(std::string_view msg);

  LogLine& Str(std::string_view key, std::string_view value);
  LogLine& Int(std::string_view key, std::int64_t value);

  void Debug() const;
  void Info() const;
  void Warn() const;
  void Error() const;

 private:
  std::string fields_;  // "\"msg\":\"...\",\"key\":value..." without braces
};

}  // namespace oltsm::server
