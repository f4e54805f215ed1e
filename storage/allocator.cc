#include "storage/allocator.h"

#include <cstddef>
#include <string>
#include <sys/types.h>

// jemalloc's control interface, if jemalloc is in the process (only
// oltsm-server links it): weak, so without it the address is null.
extern "C" int mallctl(const char* name, void* oldp, std::size_t* oldlenp, void* newp, std::size_t newlen)
    __attribute__((weak));

namespace oltsm::storage {

namespace {

bool BindOwnArena() {
  if (mallctl == nullptr) return false;
  unsigned arena = 0;
  std::size_t size = sizeof arena;
  if (mallctl("arenas.create", &arena, &size, nullptr, 0) != 0) return false;
  ssize_t never = -1;
  const std::string decay = "arena." + std::to_string(arena) + ".dirty_decay_ms";
  if (mallctl(decay.c_str(), nullptr, nullptr, &never, sizeof never) != 0) return false;
  return mallctl("thread.arena", nullptr, nullptr, &arena, sizeof arena) == 0;
}

}  // namespace

bool KeepFreedPagesOnThisThread() {
  thread_local const bool bound = BindOwnArena();
  return bound;
}

}  // namespace oltsm::storage
