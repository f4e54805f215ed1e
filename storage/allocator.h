#pragma once
// The allocator's side of a thread that allocates and frees tens of
// megabytes per task — an export of the whole map builds a 40 MB document
// and its pieces, then frees them.
//
// jemalloc, the server's allocator (docs/ARCHITECTURE.md), gives freed pages
// back to the kernel within seconds, and allocations of 8 MiB and more at
// once. Using them again costs a page fault per 4 KiB. On the 2-vCPU virtual
// machine docs/PERFORMANCE.md measures on ("Nineteenth session"), whose
// kernel does not preempt itself, that storm of madvise and page faults held
// a vCPU for tens of milliseconds per export: a real-time thread beside it
// was stopped 10–56 ms about 1.5 times per export, and the export itself took
// 0.31–0.35 s instead of 0.13–0.16 s. Keeping every freed page in the whole
// process (jemalloc's dirty_decay_ms:-1) cured it but raised the resident
// set to its peak for good and, in two full load runs against two without,
// admitted fewer frames past capacity; so only such a thread keeps its pages, in an arena
// of its own.

namespace oltsm::storage {

// Binds the calling thread to an arena of its own that never gives freed
// pages back (jemalloc: arenas.create, arena.<i>.dirty_decay_ms = -1,
// thread.arena), so the next task reuses them; memory it frees on other
// threads returns to that arena too. Its resident size stays at the largest
// task's. Once per thread: later calls return the first's answer. Without
// jemalloc in the process (tests, sanitizer builds) it does nothing and
// returns false.
bool KeepFreedPagesOnThisThread();

}  // namespace oltsm::storage
