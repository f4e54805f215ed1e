#pragma once
// What a thread of the service is, for the OS: its name (ps -L, top -H, perf
// and gdb show it) and, for background work, a lower scheduling priority.
// Lives in storage/, the lowest layer that talks to the OS, so that storage,
// api and server threads all use it.

namespace oltsm::storage {

enum class ThreadRole {
  // On the path of an answer (I/O, the map's strand, the writer, the WAL
  // sync): default priority.
  kRequest,
  // Work nothing waits for (the walk index rounds, checkpoints): nice +10,
  // so that under CPU contention answers come first and this work falls
  // behind a little more — it trails the map by design.
  kBackground,
};

// Names the calling thread (at most 15 characters are kept) and applies
// `role`. Best effort: a failure of either call is ignored.
void SetThreadRole(const char* name, ThreadRole role);

}  // namespace oltsm::storage
