#pragma once
// The process: the api::Service, the I/O thread pool, the listener, and the
// shutdown sequence on SIGINT/SIGTERM (docs/SERVER.md).

#include "server/options.h"

namespace oltsm::server {

// Serves until SIGINT or SIGTERM, then: stops accepting, lets every
// connection answer what it has read (WebSockets close 1001), calls
// Service::Shutdown (drains and commits), and returns 0 — within ~5 s.
// Returns non-zero when the data directory or the address cannot be opened.
int RunServer(const ServerOptions& options);

// main(): logging, command line, RunServer.
int Main(int argc, char** argv);

}  // namespace oltsm::server
