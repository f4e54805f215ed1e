#pragma once
// Strict JSON reading for request bodies: parse with limits, then read fields
// through ObjectReader, which names every fault by its JSON pointer and
// refuses unknown fields. The only place the API touches nlohmann's
// exceptions.

#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace oltsm::api {

// InvalidArgument if `body` nests brackets deeper than `max_depth` (counted
// outside strings), checked before anything is parsed or built for it.
core::Status CheckJsonDepth(std::string_view body, int max_depth);

// Parses `body` as JSON. InvalidArgument for invalid JSON (with the byte
// offset), nesting deeper than `max_depth`, or a non-object top level when
// `require_object`.
core::Result<nlohmann::json> ParseJsonBody(const std::string& body, int max_depth = 32,
                                           bool require_object = true);

// Appends `s` to `out` as a JSON string literal (quotes included), as
// nlohmann writes one: '"', '\\' and control characters escaped (\b \f \n \r
// \t, else \u00xx), well-formed UTF-8 kept as it is. Any other byte — `s`
// may be whatever a client sent — becomes \ufffd, so the result is valid
// JSON for any input.
void AppendJsonString(std::string& out, std::string_view s);

// UnsupportedMediaType unless the content type is application/json (parameters
// such as charset=utf-8 allowed). An empty content type is accepted.
core::Status CheckJsonContentType(const std::string& content_type);

// Reads the fields of one JSON object. Each getter records the field as known;
// Finish() fails on any field not read (unknown fields are refused).
// The first error sticks: later getters return defaults, status() reports it.
class ObjectReader {
 public:
  // `pointer` is this object's JSON pointer ("" for the root).
  ObjectReader(const nlohmann::json& object, std::string pointer);

  bool Has(const std::string& key) const;
  std::string String(const std::string& key, std::size_t max_len = 256);
  std::optional<std::string> OptString(const std::string& key, std::size_t max_len = 256);
  double Number(const std::string& key);  // finite only
  std::optional<double> OptNumber(const std::string& key);
  std::int64_t Int(const std::string& key, std::int64_t lo, std::int64_t hi);
  std::optional<std::int64_t> OptInt(const std::string& key, std::int64_t lo, std::int64_t hi);
  std::optional<bool> OptBool(const std::string& key);
  // A nested object (nullptr if absent and optional; error if not an object).
  const nlohmann::json* Object(const std::string& key, bool required);
  const nlohmann::json* Array(const std::string& key, bool required, std::size_t max_items);
  std::vector<std::string> StringArray(const std::string& key, bool required, std::size_t max_items,
                                       std::size_t max_len = 64);
  // Marks a key as known without reading it.
  void Accept(const std::string& key) { known_.insert(key); }

  std::string Pointer(const std::string& key) const { return pointer_ + "/" + key; }
  void Fail(core::Status status) {
    if (status_.ok()) status_ = std::move(status);
  }
  bool ok() const { return status_.ok(); }
  const core::Status& status() const { return status_; }
  // Unknown-field check; returns the first error.
  core::Status Finish();

 private:
  const nlohmann::json* Get(const std::string& key, bool required);
  const nlohmann::json& object_;
  std::string pointer_;
  std::set<std::string> known_;
  core::Status status_;
};

}  // namespace oltsm::api
