#include "server/loop_probe.h"

#include <boost/asio/post.hpp>

namespace oltsm::server {

namespace net = boost::asio;

LoopProbe::LoopProbe(net::io_context& ioc, api::LoopLag& lag, std::chrono::microseconds period)
    : timer_(net::make_strand(ioc)), lag_(lag), period_(period) {}

void LoopProbe::Start() { Arm(); }

void LoopProbe::Arm() {
  // Due a period after the last run (not after the last due time): a stall
  // delays one sample by the stall, not every sample after it.
  timer_.expires_after(period_);
  timer_.async_wait([self = shared_from_this()](const boost::system::error_code& ec) {
    if (ec) return;  // cancelled
    const auto ran = std::chrono::steady_clock::now();
    self->lag_.Record(self->timer_.expiry(), ran);
    self->Arm();
  });
}

void LoopProbe::Stop() {
  // The timer is touched only on its strand: by its handler, and here.
  net::post(timer_.get_executor(), [self = shared_from_this()] { self->timer_.cancel(); });
}

}  // namespace oltsm::server
