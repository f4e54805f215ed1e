#include "storage/thread_role.h"

#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cstring>

namespace oltsm::storage {

int NiceOf(ThreadRole role) {
  switch (role) {
    case ThreadRole::kInteractive: return -10;
    case ThreadRole::kRequest: return 0;
    case ThreadRole::kBackground: return 10;
    case ThreadRole::kIdle: return 0;
  }
  return 0;
}

bool SetThreadRole(const char* name, ThreadRole role) {
  char short_name[16];
  std::strncpy(short_name, name, sizeof short_name - 1);
  short_name[sizeof short_name - 1] = '\0';
  (void)pthread_setname_np(pthread_self(), short_name);
  if (role == ThreadRole::kIdle) {
    // Linux: a thread id of 0 is the calling thread; SCHED_IDLE takes
    // priority 0 and no privilege.
    const sched_param param{};
    return sched_setscheduler(0, SCHED_IDLE, &param) == 0;
  }
  const int nice = NiceOf(role);
  if (nice == 0) return true;
  // PRIO_PROCESS with a thread id sets that thread's nice value only
  // (Linux); raising it needs no privilege, lowering it below 0 does.
  return setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), nice) == 0;
}

}  // namespace oltsm::storage
