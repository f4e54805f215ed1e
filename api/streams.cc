// WebSocket streams (DESIGN §6): the robot frame stream and operator events.
//
// Robot stream /v1/maps/{map}/stream?robot=ID: one frame per text message,
// one answer per frame, in order, with the HTTP route's semantics. An invalid
// frame is answered with a problem+json (with its seq when readable) and the
// stream stays open; unparseable JSON closes 1007; a frame of another robot
// closes 1008; over the token's rate: {"type":"slow_down","retry_after_ms"}.

#include <chrono>
#include <deque>
#include <nlohmann/json.hpp>

#include "api/frame_json.h"
#include "api/handlers.h"
#include "api/json_util.h"
#include "api/map_runtime.h"
#include "api/metrics.h"
#include "api/problem.h"
#include "api/result_json.h"
#include "api/stream.h"

namespace oltsm::api {

using nlohmann::json;

namespace {

double MonotonicSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// A problem as a stream message: the problem+json body, marked as such.
json ProblemMessage(const core::Status& status) {
  json p = json::parse(ProblemResponse(status).body);
  p["type_of_answer"] = "problem";
  return p;
}

// Answers leave in message order even when commits answer out of order
// (a duplicate or an error is known before an earlier frame commits). A
// robot that stops reading its answers fills the connection's queue: the
// answer that does not fit is not dropped silently (the robot would wait for
// it forever) — the stream closes 1008, and the robot reconnects and resends
// what is unanswered (idempotent: committed frames come back duplicate).
class OrderedAnswers {
 public:
  explicit OrderedAnswers(std::shared_ptr<StreamSink> sink) : sink_(std::move(sink)) {}
  std::uint64_t Reserve() {
    std::lock_guard lock(mutex_);
    slots_.emplace_back();
    return next_++;
  }
  // Sends `text` now, ahead of answers still being computed (the stream's
  // slow_down=immediate); the same overflow rule as Fill.
  void SendNow(std::string text) {
    std::lock_guard lock(mutex_);
    if (!overflowed_ && !sink_->Send(std::move(text))) {
      overflowed_ = true;
      sink_->Close(1008, "answers not read: outgoing queue full");
    }
  }
  void Fill(std::uint64_t ticket, std::string text) {
    std::lock_guard lock(mutex_);
    slots_[ticket - first_] = std::move(text);
    while (!slots_.empty() && slots_.front()) {
      if (!overflowed_ && !sink_->Send(std::move(*slots_.front()))) {
        overflowed_ = true;  // nothing after it may go out: answers would skip one
        sink_->Close(1008, "answers not read: outgoing queue full");
      }
      slots_.pop_front();
      ++first_;
    }
  }

 private:
  std::mutex mutex_;  // guards slots_, first_, next_, overflowed_
  bool overflowed_ = false;
  std::shared_ptr<StreamSink> sink_;
  std::deque<std::optional<std::string>> slots_;
  std::uint64_t first_ = 0;
  std::uint64_t next_ = 0;
};

class RobotStream : public StreamHandler {
 public:
  RobotStream(App& app, std::shared_ptr<MapRuntime> map, Principal principal, std::string robot,
              std::shared_ptr<StreamSink> sink, bool immediate_slow_down)
      : app_(app),
        map_(std::move(map)),
        principal_(std::move(principal)),
        robot_(std::move(robot)),
        sink_(sink),
        answers_(std::make_shared<OrderedAnswers>(sink)),
        immediate_slow_down_(immediate_slow_down) {}

  void OnMessage(std::string text) override {
    FrameMessage message = FrameMessageFromText(text, map_->settings());
    if (!message.is_object) {
      sink_->Close(1007, "message is not a JSON object");
      return;
    }
    if (message.robot_id && *message.robot_id != robot_) {
      answers_->Fill(answers_->Reserve(), json{{"type", "error"}, {"detail", "frame of another robot"}}.dump());
      sink_->Close(1008, "frame of another robot than the stream's");
      return;
    }
    if (!message.status.ok()) {
      json p = ProblemMessage(message.status);
      if (message.seq) p["seq"] = *message.seq;
      answers_->Fill(answers_->Reserve(), p.dump());
      return;
    }
    core::Frame* frame = &message.frame;
    // Over the token's rate, or past the map's capacity (admission by
    // sojourn): nothing applied, the robot comes back after retry_after_ms.
    // As over HTTP, a frame refused for capacity is not charged to the token.
    const char* reason = nullptr;
    const double now = MonotonicSeconds();
    core::Status refused = app_.auth().WouldAdmit(principal_, now);
    if (!refused.ok()) {
      reason = "rate";
    } else if (refused = map_->Offer(); !refused.ok()) {
      reason = "capacity";
    } else if (refused = app_.auth().Admit(principal_, now); !refused.ok()) {
      reason = "rate";
    }
    if (reason) {
      std::string slow_down = json{{"type", "slow_down"},
                                   {"seq", frame->seq},
                                   {"retry_after_ms", refused.retry_after_ms()},
                                   {"reason", reason}}
                                  .dump();
      // slow_down=immediate: out at once, ahead of earlier frames' answers
      // still waiting for their commit (the robot matches it by seq).
      if (immediate_slow_down_) return answers_->SendNow(std::move(slow_down));
      answers_->Fill(answers_->Reserve(), std::move(slow_down));
      return;
    }
    // Tickets follow message order whichever messages take one: messages
    // arrive one at a time.
    const std::uint64_t ticket = answers_->Reserve();
    std::vector<core::Frame> frames;
    frames.push_back(std::move(*frame));
    const std::string map_name = map_->settings().name;
    auto answers = answers_;
    ServiceMetrics* metrics = &app_.metrics();  // the App outlives every stream
    const std::int64_t seq = frames.front().seq;
    map_->SubmitFrames(std::move(frames), [answers, ticket, map_name, metrics, seq](core::Result<std::vector<FrameOutcome>> r) {
      if (r.ok()) RecordFrames(*metrics, map_name, *r);
      if (!r.ok()) {
        json p = ProblemMessage(r.status());
        p["seq"] = seq;  // the robot matches every answer to its frame
        return answers->Fill(ticket, p.dump());
      }
      answers->Fill(ticket, FrameOutcomeToJson(r->front(), map_name).dump());
    });
  }
  void OnClose() override {}

 private:
  App& app_;
  std::shared_ptr<MapRuntime> map_;
  Principal principal_;
  std::string robot_;
  std::shared_ptr<StreamSink> sink_;
  std::shared_ptr<OrderedAnswers> answers_;
  const bool immediate_slow_down_;
};

class EventStream : public StreamHandler {
 public:
  EventStream(std::shared_ptr<MapRuntime> map, std::shared_ptr<StreamSink> sink) : map_(std::move(map)) {
    id_ = map_->events().Subscribe(std::move(sink), map_->snapshot()->revision);
  }
  ~EventStream() override { map_->events().Unsubscribe(id_); }
  void OnMessage(std::string) override {}  // operators only listen
  void OnClose() override { map_->events().Unsubscribe(id_); }

 private:
  std::shared_ptr<MapRuntime> map_;
  std::uint64_t id_ = 0;
};

}  // namespace

core::Result<std::unique_ptr<StreamHandler>> App::OpenStream(const HttpRequest& upgrade,
                                                             std::shared_ptr<StreamSink> sink) {
  Router streams;
  streams.Add({"GET", "/v1/maps/{map}/stream", Access::kRobot, nullptr});
  streams.Add({"GET", "/v1/maps/{map}/events", Access::kOperator, nullptr});
  RequestContext ctx;
  auto route = streams.Match(upgrade, &ctx);
  if (!route.ok()) return route.status();
  if (core::Status st = CheckAccess(**route, ctx, auth()); !st.ok()) return st;
  auto map = GetMap(ctx.params["map"]);
  if (!map.ok()) return map.status();
  if ((*route)->pattern.ends_with("/events")) {
    return std::unique_ptr<StreamHandler>(new EventStream(*map, std::move(sink)));
  }
  auto robot = ctx.query.find("robot");
  if (robot == ctx.query.end() || robot->second.empty()) {
    return core::InvalidArgument("the robot query parameter is required", "robot");
  }
  if (ctx.principal.role == Role::kRobot && robot->second != ctx.principal.robot_id) {
    return core::Status(core::StatusCode::kPermissionDenied,
                        "this token may only stream as robot " + ctx.principal.robot_id, "robot");
  }
  // slow_down=in_order (the default): every answer, slow_down included, in
  // message order; slow_down=immediate: a slow_down leaves as soon as its
  // frame is refused, ahead of earlier frames' answers.
  bool immediate_slow_down = false;
  if (auto mode = ctx.query.find("slow_down"); mode != ctx.query.end()) {
    if (mode->second == "immediate") {
      immediate_slow_down = true;
    } else if (mode->second != "in_order") {
      return core::InvalidArgument("slow_down must be in_order or immediate", "slow_down");
    }
  }
  return std::unique_ptr<StreamHandler>(
      new RobotStream(*this, *map, ctx.principal, robot->second, std::move(sink), immediate_slow_down));
}

}  // namespace oltsm::api
