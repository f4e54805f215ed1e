#pragma once
// The import body (POST /v1/maps/{map}/import, docs/API.md "Import", up to
// 16 MB) decoded while it streams in: the bytes go through the push JSON
// parser (api/json_push.h) and its events straight into ImportNode /
// ImportEdge records, each field validated as it arrives. Memory is the
// records plus the token being read and one node's `extra` object, never the
// body nor a DOM of it.

#include <memory>
#include <string_view>

#include "api/export.h"
#include "api/http.h"
#include "core/map_settings.h"
#include "core/status.h"

namespace oltsm::api {

class ImportDecoder final : public BodyDecoder {
 public:
  // Classes are resolved against `settings` (the map's, at the start of the
  // upload; a map's settings do not change).
  explicit ImportDecoder(core::MapSettings settings);
  ~ImportDecoder() override;
  ImportDecoder(const ImportDecoder&) = delete;
  ImportDecoder& operator=(const ImportDecoder&) = delete;

  // The next bytes. InvalidArgument at a JSON syntax error or nesting deeper
  // than 32 (the rest need not be read). A field fault does not stop the
  // feed: the rest is only syntax-checked, so that a syntax error anywhere
  // wins over a field fault, as when a whole body was parsed first; Finish
  // reports it.
  core::Status Feed(std::string_view bytes) override;

  // The body ended: the first fault in document order, or the checks that
  // need the whole file (an edge's ends, duplicate edges, positions for the
  // edge rule, aliases), then the plan (nodes sorted by file id). Call once.
  core::Result<ImportPlan> Finish();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The same for a body held whole (tests, callers of the handler as a plain
// function): one Feed of `body`, then Finish.
core::Result<ImportPlan> ImportPlanFromText(std::string_view body, const core::MapSettings& settings);

}  // namespace oltsm::api
