#pragma once
// The frame wire shape (docs/DATASETS.md; one line of a .frames.jsonl) →
// core::Frame, for the in-process evaluation. Clients never link api/, so
// this is the tool's own small adapter: it reads what the generator and the
// converters write and leaves strict request validation to the server
// (core::ValidateFrame still runs on every decoded frame).

#include <nlohmann/json_fwd.hpp>
#include <string>

#include "core/frame.h"
#include "core/map_settings.h"
#include "core/status.h"

namespace oltsm::eval {

// Decodes one frame from its JSON text and validates it against `settings`.
// InvalidArgument (naming the field when known) for malformed JSON, a
// missing member or a frame that fails core::ValidateFrame.
[[nodiscard]] core::Result<core::Frame> DecodeFrame(const std::string& line, const core::MapSettings& settings);

// Same, from a parsed value.
[[nodiscard]] core::Result<core::Frame> DecodeFrameJson(const nlohmann::json& value, const core::MapSettings& settings);

}  // namespace oltsm::eval
