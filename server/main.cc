// oltsm-server: see server/server.h and docs/SERVER.md.
#include "server/server.h"

#ifdef OLTSM_WITH_JEMALLOC
// jemalloc's options, read when it starts (MALLOC_CONF in the environment
// overrides them). dirty_decay_ms:-1: pages the server frees stay mapped for
// reuse instead of going back to the kernel a few seconds later. Giving them
// back is an madvise, and using them again a page fault per 4 KiB — on a
// virtual machine like the one docs/PERFORMANCE.md measures on ("Nineteenth
// session"), whose kernel does not preempt itself, a storm of both holds a
// vCPU for tens of milliseconds: a 37 MB export of the campus map took
// 0.31–0.35 s with the default decay and 0.13–0.16 s without it, and a
// real-time thread beside it was stopped 10–56 ms about 1.5 times per export
// against never. The price: the resident set stays at its peak (the 10k-node
// load phase: 215 MiB against 148).
extern "C" {
// NOLINTNEXTLINE(readability-identifier-naming): the name jemalloc looks up
const char* malloc_conf = "dirty_decay_ms:-1";
}
#endif

int main(int argc, char** argv) { return oltsm::server::Main(argc, argv); }
