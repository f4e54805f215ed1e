#include "server/stream.h"

#include <string_view>

namespace oltsm::server {

bool IsStreamTarget(const std::string& target) {
  std::string_view path(target);
  path = path.substr(0, path.find('?'));
  constexpr std::string_view kPrefix = "/v1/maps/";
  if (!path.starts_with(kPrefix)) return false;
  path.remove_prefix(kPrefix.size());
  const std::size_t slash = path.find('/');
  if (slash == 0 || slash == std::string_view::npos) return false;
  const std::string_view rest = path.substr(slash);
  return rest == "/stream" || rest == "/events";
}

StreamOpener ServiceStreamOpener(api::Service& service) {
  return [&service](const api::HttpRequest& upgrade, std::shared_ptr<StreamSink> sink) {
    return service.OpenStream(upgrade, std::move(sink));
  };
}

}  // namespace oltsm::server
