// The route table of the service, in one file (DESIGN §6, STYLE.md): every
// endpoint, its method, who may call it, and the handler that answers it.
// The OpenAPI document (api/openapi.json) describes the same table.

#include "api/handlers.h"

namespace oltsm::api {

void AddRoutes(Router& router, App& app) {
  auto bind = [&app](void (App::*method)(RequestContext, Respond)) {
    return [&app, method](RequestContext ctx, Respond respond) { (app.*method)(std::move(ctx), std::move(respond)); };
  };
  auto bind_body = [&app](core::Result<std::shared_ptr<BodyDecoder>> (App::*method)(RequestContext&)) {
    return [&app, method](RequestContext& ctx) { return (app.*method)(ctx); };
  };
  // method, pattern, access, handler[, decoder of a body read as it streams]
  router.Add({"GET", "/healthz", Access::kPublic, bind(&App::Healthz)});
  router.Add({"GET", "/readyz", Access::kPublic, bind(&App::Readyz)});
  router.Add({"POST", "/v1/maps", Access::kAdmin, bind(&App::CreateMap)});
  router.Add({"GET", "/v1/maps", Access::kOperator, bind(&App::ListMaps)});
  router.Add({"GET", "/v1/maps/{map}", Access::kOperator, bind(&App::GetMapInfo)});
  router.Add({"DELETE", "/v1/maps/{map}", Access::kAdmin, bind(&App::DeleteMap)});
  router.Add({"POST", "/v1/maps/{map}/frames", Access::kRobot, bind(&App::PostFrames)});
  router.Add({"POST", "/v1/maps/{map}/localize", Access::kRobot, bind(&App::Localize)});
  router.Add({"GET", "/v1/maps/{map}/robots", Access::kOperator, bind(&App::ListRobots)});
  router.Add({"GET", "/v1/maps/{map}/robots/{robot}", Access::kOperator, bind(&App::GetRobot)});
  router.Add({"GET", "/v1/maps/{map}/nodes", Access::kOperator, bind(&App::ListNodes)});
  router.Add({"GET", "/v1/maps/{map}/nodes/{id}", Access::kOperator, bind(&App::GetNode)});
  router.Add({"GET", "/v1/maps/{map}/nodes/{id}/neighbors", Access::kOperator, bind(&App::GetNeighbours)});
  router.Add({"GET", "/v1/maps/{map}/edges", Access::kOperator, bind(&App::ListEdges)});
  router.Add({"GET", "/v1/maps/{map}/export", Access::kOperator, bind(&App::Export)});
  router.Add({"POST", "/v1/maps/{map}/import", Access::kAdmin, bind(&App::Import), bind_body(&App::BeginImport)});
  router.Add({"POST", "/v1/maps/{map}/snapshot", Access::kAdmin, bind(&App::Snapshot)});
  router.Add({"GET", "/v1/maps/{map}/stats", Access::kOperator, bind(&App::Stats)});
  router.Add({"GET", "/metrics", Access::kPublic, bind(&App::Metrics)});
  router.Add({"GET", "/openapi.json", Access::kPublic, bind(&App::OpenApi)});
}

}  // namespace oltsm::api
