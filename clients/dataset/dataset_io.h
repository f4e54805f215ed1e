#pragma once
// Small file helpers for the dataset tools: whole-file reads, line splitting,
// CSV fields, checked numbers, and writes that report errors as Status.

#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace oltsm::dataset {

// The file's bytes; NotFound if it cannot be opened.
[[nodiscard]] core::Result<std::string> ReadFile(const std::string& path);
// The file's lines without their '\n' (and '\r'); NotFound if it cannot be opened.
[[nodiscard]] core::Result<std::vector<std::string>> ReadLines(const std::string& path);
// Writes `bytes` to `path` (truncating); Internal if it cannot.
[[nodiscard]] core::Status WriteFile(const std::string& path, std::string_view bytes);
// Creates `dir` and its parents; Internal if it cannot.
[[nodiscard]] core::Status MakeDirs(const std::string& dir);
// True if `path` exists.
bool PathExists(const std::string& path);
// Splits on `sep`, keeping empty fields; with sep = ' ' runs of blanks
// count as one separator and leading blanks are skipped.
std::vector<std::string_view> SplitFields(std::string_view line, char sep);
// The whole field as a finite double / integer; false if it is not one.
bool ParseDouble(std::string_view text, double* out);
bool ParseInt(std::string_view text, long long* out);

}  // namespace oltsm::dataset
