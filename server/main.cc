// oltsm-server: see server/server.h and docs/SERVER.md.
#include "server/server.h"

int main(int argc, char** argv) { return oltsm::server::Main(argc, argv); }
