#include "clients/perception/file_text.h"

#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace oltsm::perception {

core::Result<std::string> ReadFileText(const std::string& path, const std::string& what) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return core::NotFound(what + " " + path + ": cannot be read (missing or not a file)");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return core::NotFound(what + " " + path + ": cannot be read (missing or not a file)");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return core::NotFound(what + " " + path + ": read error");
  return text.str();
}

bool HasSuffix(const std::string& path, const std::string& suffix) {
  if (path.size() < suffix.size()) return false;
  for (std::size_t i = 0; i < suffix.size(); ++i) {
    const char a = static_cast<char>(std::tolower(static_cast<unsigned char>(path[path.size() - suffix.size() + i])));
    const char b = static_cast<char>(std::tolower(static_cast<unsigned char>(suffix[i])));
    if (a != b) return false;
  }
  return true;
}

}  // namespace oltsm::perception
