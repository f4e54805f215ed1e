#pragma once
// Whole-file reads for the perception loaders (internal to oltsm::perception).

#include <string>

#include "core/status.h"

namespace oltsm::perception {

// The bytes of `path`. NotFound naming `what` and the path when the file is
// missing or unreadable.
core::Result<std::string> ReadFileText(const std::string& path, const std::string& what);

// True when `path` ends with `suffix`, compared case-insensitively.
bool HasSuffix(const std::string& path, const std::string& suffix);

}  // namespace oltsm::perception
