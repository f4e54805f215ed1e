#pragma once
// The seam between the WebSocket plumbing (server/websocket_session.*) and the
// streams the service speaks over it: robot frame streams and operator events.

#include <memory>
#include <string>

#include "core/status.h"

namespace oltsm::api {

// What a stream handler may do to its connection. Thread-safe; calls after
// the stream has closed are ignored.
class StreamSink {
 public:
  virtual ~StreamSink() = default;
  // Queues one text message for the client, after those queued before it.
  // Returns false, dropping `text`, when the outgoing queue is full: the
  // client stopped reading.
  virtual bool Send(std::string text) = 0;
  // Closes the stream with `code` (RFC 6455: 1000 normal, 1008 policy, 1007
  // bad payload, 1011 internal, ...) once the queued messages are out.
  virtual void Close(int code, std::string reason) = 0;
};

// The application side of one stream. Calls are serialized: never two at once.
class StreamHandler {
 public:
  virtual ~StreamHandler() = default;
  // One complete text message (valid UTF-8, ≤ 64 KB), in arrival order.
  virtual void OnMessage(std::string text) = 0;
  // The stream ended, either side; nothing is called after this.
  virtual void OnClose() = 0;
};

}  // namespace oltsm::api
