#pragma once
// Lanes: the threads one computation may spread over (DESIGN §8: a
// localization answers within 50 ms on a 10k-node map while ingest runs).
// Most of a localization is eq. 6 for a few hundred (query node, map node)
// pairs, each pair independent of the others; run on two lanes, a query
// takes about half the time on an idle machine, and on a busy one its two
// threads hold two shares of the CPU instead of one.
//
// core/ declares the interface only; the service supplies the threads
// (api/helper_lanes.h). Without lanes every caller computes alone, the same
// answer.

#include <cstddef>
#include <functional>

namespace oltsm::core {

class Lanes {
 public:
  virtual ~Lanes() = default;
  // Lanes that may run at once; the calling thread is lane 0.
  virtual int count() const = 0;
  // Calls fn(lane, task) once for every task in [0, tasks), each lane one
  // task at a time, and returns when every call has returned. fn must not
  // throw. Tasks must not depend on one another's order.
  virtual void Run(std::size_t tasks, const std::function<void(int lane, std::size_t task)>& fn) = 0;
};

}  // namespace oltsm::core
