#include "storage/thread_role.h"

#include <pthread.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cstring>

namespace oltsm::storage {

void SetThreadRole(const char* name, ThreadRole role) {
  char short_name[16];
  std::strncpy(short_name, name, sizeof short_name - 1);
  short_name[sizeof short_name - 1] = '\0';
  (void)pthread_setname_np(pthread_self(), short_name);
  if (role == ThreadRole::kBackground) {
    // PRIO_PROCESS with a thread id sets that thread's nice value only
    // (Linux); raising it needs no privilege.
    (void)setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), 10);
  }
}

}  // namespace oltsm::storage
