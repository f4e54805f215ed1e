#pragma once
// What a thread of the service is, for the OS: its name (ps -L, top -H, perf
// and gdb show it) and its scheduling priority. Lives in storage/, the lowest
// layer that talks to the OS, so that storage, api and server threads all
// use it.
//
// Four levels, because the two cores are shared by four kinds of work:
//
//   kInteractive  nice −10   a global localization a client waits on: tens
//                            of milliseconds of CPU that, at the default
//                            priority, the fleet's ingest threads would
//                            stretch 2× (docs/PERFORMANCE.md "Eleventh
//                            session"); it is a few percent of the CPU, so
//                            ingest loses little to it
//   kRequest      nice 0     the path of a frame's answer (I/O, the map's
//                            strand, the writer, the WAL sync)
//   kBackground   nice +10   work nothing waits for (index rounds, place
//                            queries, layout solves, checkpoints): it trails
//                            the map by design and falls behind a little
//                            more under contention
//   kIdle         SCHED_IDLE a large read an operator waits for (an export of
//                            the whole map: tens of MB, most of a second):
//                            it runs when a core would idle, and yields to
//                            any other thread at once; at nice +10 two
//                            operators each exporting once a second made
//                            admission refuse 13–23 % of the robots' frames,
//                            under SCHED_IDLE 0–5 % (docs/PERFORMANCE.md
//                            "Sixteenth session"). Needs no privilege.
//
// A negative nice value needs privilege (CAP_SYS_NICE, or RLIMIT_NICE ≥ 30,
// e.g. systemd's LimitNICE=-10): without it an interactive thread keeps
// nice 0 and the service runs as before, only its localizations under load
// are slower.

namespace oltsm::storage {

enum class ThreadRole {
  kInteractive,
  kRequest,
  kBackground,
  kIdle,
};

// The nice value `role` asks for (kIdle: 0, under SCHED_IDLE).
int NiceOf(ThreadRole role);

// Names the calling thread (at most 15 characters are kept) and applies
// `role`'s priority. Best effort: the name or the priority may fail to be
// set (a priority above the default without privilege); returns whether the
// priority was applied.
bool SetThreadRole(const char* name, ThreadRole role);

}  // namespace oltsm::storage
