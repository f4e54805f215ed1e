#include "api/service.h"

#include <algorithm>
#include <chrono>
#include <future>
#include <thread>
#include <nlohmann/json.hpp>

#include "api/handlers.h"
#include "api/problem.h"
#include "api/router.h"

namespace oltsm::api {

struct Service::Impl {
  std::unique_ptr<App> app;
  Router router;
  std::thread opener;  // open_maps_in_background: opens the listed maps
};

namespace {

double MonotonicSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

core::Result<std::unique_ptr<Service>> Service::Open(const ServiceOptions& options) {
  auto catalog = storage::Catalog::Open(options.data_dir);
  if (!catalog.ok()) return catalog.status();
  std::unique_ptr<Authenticator> auth;
  if (options.tokens_file.empty()) {
    auth = Authenticator::AllowAll();
  } else {
    auto loaded = Authenticator::FromFile(options.tokens_file);
    if (!loaded.ok()) return loaded.status();
    auth = std::move(*loaded);
  }
  auto impl = std::make_unique<Impl>();
  impl->app = std::make_unique<App>(options, std::move(*catalog), std::move(auth));
  AddRoutes(impl->router, *impl->app);
  if (!options.open_maps_in_background) {
    if (core::Status st = impl->app->OpenAllMaps(); !st.ok()) return st;
    impl->app->set_ready(true);
    return std::unique_ptr<Service>(new Service(std::move(impl)));
  }
  // Listed now (a catalog that cannot be read fails the start), opened on a
  // thread: requests for a map are 503 until it is open, /readyz until all are.
  auto listed = impl->app->ListMapsToOpen();
  if (!listed.ok()) return listed.status();
  impl->opener = std::thread([app = impl->app.get(), maps = std::move(*listed), done = options.maps_opened] {
    const core::Status st = app->OpenListed(maps);
    if (app->shutting_down()) return;  // stopped before or while opening: neither ready nor failed
    if (st.ok()) app->set_ready(true);
    if (done) done(st);
  });
  return std::unique_ptr<Service>(new Service(std::move(impl)));
}

Service::Service(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Service::~Service() {
  Shutdown();
  if (impl_ && impl_->opener.joinable()) impl_->opener.join();
}

void Service::Handle(HttpRequest request, Respond respond) {
  RequestContext ctx;
  auto route = impl_->router.Match(request, &ctx);
  if (!route.ok()) return respond(ProblemResponse(route.status()));
  // Latency per route, from here to the answer.
  respond = [respond, app = impl_->app.get(), pattern = (*route)->pattern, method = ctx.request.method,
             map = ctx.params.count("map") ? ctx.params.at("map") : std::string(),
             arrived = std::chrono::steady_clock::now()](HttpResponse r) {
    RecordRequest(app->metrics(), pattern, method, map, r.status,
                  std::chrono::duration<double>(std::chrono::steady_clock::now() - arrived).count());
    respond(std::move(r));
  };
  if (core::Status st = CheckAccess(**route, ctx, impl_->app->auth()); !st.ok()) {
    return respond(ProblemResponse(st));
  }
  // Per-token rate limit: one unit per request here; robot routes charge one
  // unit per frame in their handler instead.
  if ((*route)->access != Access::kPublic && (*route)->access != Access::kRobot) {
    if (core::Status st = impl_->app->auth().Admit(ctx.principal, MonotonicSeconds()); !st.ok()) {
      return respond(ProblemResponse(st));
    }
  }
  try {
    (*route)->handler(std::move(ctx), respond);
  } catch (const std::exception& e) {
    // A throwing library escaped its adapter: a bug, answered as 500.
    respond(ProblemResponse(core::Internal(std::string("unexpected error: ") + e.what())));
  }
}

core::Result<std::shared_ptr<BodyDecoder>> Service::BeginBody(const HttpRequest& head) {
  RequestContext ctx;
  auto route = impl_->router.Match(head, &ctx);
  if (!route.ok() || !(*route)->begin_body) return std::shared_ptr<BodyDecoder>();
  // Access first, as Handle() checks it (which checks it again: the rate
  // limit is charged there, once).
  OLTSM_RETURN_IF_ERROR(CheckAccess(**route, ctx, impl_->app->auth()));
  try {
    return (*route)->begin_body(ctx);
  } catch (const std::exception& e) {
    return core::Internal(std::string("unexpected error: ") + e.what());
  }
}

core::Result<std::unique_ptr<StreamHandler>> Service::OpenStream(const HttpRequest& upgrade,
                                                                 std::shared_ptr<StreamSink> sink) {
  if (impl_->app->shutting_down()) return core::Unavailable("shutting down", 1000);
  return impl_->app->OpenStream(upgrade, std::move(sink));
}

HttpResponse Service::HandleSync(HttpRequest request) {
  auto promise = std::make_shared<std::promise<HttpResponse>>();
  auto future = promise->get_future();
  Handle(std::move(request), [promise](HttpResponse r) { promise->set_value(std::move(r)); });
  return future.get();
}

bool Service::Ready() const { return impl_ && impl_->app->ready() && !impl_->app->shutting_down(); }

LoopLag& Service::loop_lag() { return impl_->app->loop_lag(); }

int Service::LocalizeNice() const { return impl_ ? impl_->app->localize_nice() : 0; }

void Service::Shutdown() {
  if (!impl_ || impl_->app->shutting_down()) return;
  impl_->app->set_shutting_down();
  // A map being opened finishes opening first (the opener stops before the
  // next one), so that CloseAll closes it with the others.
  if (impl_->opener.joinable()) impl_->opener.join();
  impl_->app->CloseAll();
}

namespace {

bool PathEndsWith(const std::string& target, const std::string& suffix) {
  const std::size_t end = std::min(target.find('?'), target.size());
  return end >= suffix.size() && target.compare(end - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

bool MayStreamBody(const std::string& method, const std::string& target) {
  return method == "POST" && PathEndsWith(target, "/import");
}

std::size_t BodyLimitFor(const std::string& method, const std::string& target) {
  constexpr std::size_t kKiB = 1024;
  auto ends_with = [&](const std::string& suffix) { return PathEndsWith(target, suffix); };
  if (MayStreamBody(method, target)) return 16 * kKiB * kKiB;
  if (method == "POST" && (ends_with("/frames") || ends_with("/localize"))) return 64 * kKiB;
  return 16 * kKiB;
}

}  // namespace oltsm::api
