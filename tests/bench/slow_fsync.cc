// A slow disk for load runs (docs/PERFORMANCE.md "Fifteenth session"):
// preloaded into the server, every fsync and fdatasync first sleeps
// $OLTSM_SLOW_FSYNC_US microseconds, then makes the real call.
//
//   LD_PRELOAD=build/lib/liboltsm_slow_fsync.so OLTSM_SLOW_FSYNC_US=5000
//     build/bin/oltsm-server --data-dir ...   (one command line)
//
// For measurements only: it changes no durability, only time.
#include <dlfcn.h>

#include <chrono>
#include <cstdlib>
#include <thread>

namespace {

using SyncFn = int (*)(int);

void Nap() {
  static const long us = [] {
    const char* e = std::getenv("OLTSM_SLOW_FSYNC_US");
    return e ? std::atol(e) : 0L;
  }();
  if (us > 0) std::this_thread::sleep_for(std::chrono::microseconds(us));
}

SyncFn Real(const char* name) { return reinterpret_cast<SyncFn>(dlsym(RTLD_NEXT, name)); }

}  // namespace

extern "C" int fsync(int fd) {
  static const SyncFn real = Real("fsync");
  Nap();
  return real(fd);
}

extern "C" int fdatasync(int fd) {
  static const SyncFn real = Real("fdatasync");
  Nap();
  return real(fd);
}
