#pragma once
// Measures the I/O threads' event-loop lag (api/loop_lag.h): a timer on
// their io_context, due every `period`, records how late its handler ran.
// Its handler only reads the clock and re-arms the timer, so it costs a
// wake-up per period (5 ms: 200/s).

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>

#include <chrono>
#include <memory>

#include "api/loop_lag.h"

namespace oltsm::server {

class LoopProbe : public std::enable_shared_from_this<LoopProbe> {
 public:
  LoopProbe(boost::asio::io_context& ioc, api::LoopLag& lag, std::chrono::microseconds period);
  // Arms the first timer. Call once.
  void Start();
  // Cancels the timer (through the probe's strand, so after a handler that
  // may be running). Thread-safe.
  void Stop();

 private:
  void Arm();

  boost::asio::steady_timer timer_;  // on a strand of its own: its handler and Stop
  api::LoopLag& lag_;
  const std::chrono::microseconds period_;
};

}  // namespace oltsm::server
