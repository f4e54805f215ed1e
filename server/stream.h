#pragma once
// The seam between the WebSocket plumbing (server/websocket_session.*) and
// the application that speaks over it (robot frame streams, operator events).

#include <functional>
#include <memory>
#include <string>

#include "api/http.h"
#include "api/service.h"
#include "api/stream.h"
#include "core/status.h"

namespace oltsm::server {

// The stream interfaces live in api/ (api/stream.h); the server only carries
// the bytes.
using StreamSink = api::StreamSink;
using StreamHandler = api::StreamHandler;

// Decides an upgrade request (`/v1/maps/{map}/stream?robot=ID`,
// `/v1/maps/{map}/events`): a handler, or a Status answered as problem+json
// instead of the upgrade (401, 403, 404, ...). `sink` stays valid as long as
// the handler holds it and does not keep the connection alive.
using StreamOpener = std::function<core::Result<std::unique_ptr<StreamHandler>>(
    const api::HttpRequest& upgrade, std::shared_ptr<StreamSink> sink)>;

// True when `target`'s path (query ignored) is one the server upgrades:
// /v1/maps/{map}/stream or /v1/maps/{map}/events, {map} non-empty.
bool IsStreamTarget(const std::string& target);

// The service's streams: Service::OpenStream decides each upgrade.
StreamOpener ServiceStreamOpener(api::Service& service);

}  // namespace oltsm::server
