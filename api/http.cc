#include "api/http.h"

namespace oltsm::api {

const std::string& HttpRequest::Header(const std::string& name) const {
  static const std::string kEmpty;
  auto it = headers.find(name);
  return it == headers.end() ? kEmpty : it->second;
}

}  // namespace oltsm::api
