#include "server/log.h"

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include <memory>

namespace oltsm::server {

void InitLogging() {
  auto logger = spdlog::stdout_logger_mt("oltsm");
  // The message (%v) is the JSON fields after "level"; see LogLine.
  logger->set_pattern(R"({"ts":"%Y-%m-%dT%H:%M:%S.%fZ","level":"%l",%v})",
                      spdlog::pattern_time_type::utc);
  logger->set_level(spdlog::level::info);
  logger->flush_on(spdlog::level::debug);
  spdlog::set_default_logger(std::move(logger));
}

LogLine::LogLine(std::string_view msg) {
  fields_ = "\"msg\":";
  AppendJsonString(fields_, msg);
}

LogLine& LogLine::Str(std::string_view key, std::string_view value) {
  fields_.push_back(',');
  AppendJsonString(fields_, key);
  fields_.push_back(':');
  AppendJsonString(fields_, value);
  return *this;
}

LogLine& LogLine::Int(std::string_view key, std::int64_t value) {
  fields_.push_back(',');
  AppendJsonString(fields_, key);
  fields_.push_back(':');
  fields_ += std::to_string(value);
  return *this;
}

void LogLine::Debug() const { spdlog::default_logger_raw()->log(spdlog::level::debug, fields_); }
void LogLine::Info() const { spdlog::default_logger_raw()->log(spdlog::level::info, fields_); }
void LogLine::Warn() const { spdlog::default_logger_raw()->log(spdlog::level::warn, fields_); }
void LogLine::Error() const { spdlog::default_logger_raw()->log(spdlog::level::err, fields_); }

}  // namespace oltsm::server
