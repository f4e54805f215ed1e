#include "storage/thread_role.h"

#include <pthread.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cstring>

namespace oltsm::storage {

int NiceOf(ThreadRole role) {
  switch (role) {
    case ThreadRole::kInteractive: return -10;
    case ThreadRole::kRequest: return 0;
    case ThreadRole::kBackground: return 10;
  }
  return 0;
}

bool SetThreadRole(const char* name, ThreadRole role) {
  char short_name[16];
  std::strncpy(short_name, name, sizeof short_name - 1);
  short_name[sizeof short_name - 1] = '\0';
  (void)pthread_setname_np(pthread_self(), short_name);
  const int nice = NiceOf(role);
  if (nice == 0) return true;
  // PRIO_PROCESS with a thread id sets that thread's nice value only
  // (Linux); raising it needs no privilege, lowering it below 0 does.
  return setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), nice) == 0;
}

}  // namespace oltsm::storage
