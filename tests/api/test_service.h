#pragma once
// A Service over a fresh data directory in the build tree, and request helpers.

#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include <gtest/gtest.h>

#include "api/service.h"

namespace oltsm::api::testing {

inline std::string FreshDir(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(OLTSM_TEST_TMP) / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

inline HttpRequest Req(std::string method, std::string target, std::string body = "",
                       std::string token = "") {
  HttpRequest r;
  r.method = std::move(method);
  r.target = std::move(target);
  r.body = std::move(body);
  if (!r.body.empty()) r.headers["content-type"] = "application/json";
  if (!token.empty()) r.headers["authorization"] = "Bearer " + token;
  return r;
}

// A Service over `dir` with default options (access checks off).
inline std::unique_ptr<Service> Open(const std::string& dir) {
  ServiceOptions o;
  o.data_dir = dir;
  auto s = Service::Open(o);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return s.ok() ? std::move(*s) : nullptr;
}

inline nlohmann::json Json(const HttpResponse& r) {
  return r.body.empty() ? nlohmann::json() : nlohmann::json::parse(r.body);
}

}  // namespace oltsm::api::testing
