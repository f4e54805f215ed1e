#include "core/mapper.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <random>
#include <thread>

#include "core/layout.h"
#include "core/localizer_place_matcher.h"
#include "tests/core/sim_world.h"

namespace oltsm::core {
namespace {

using sim::Drive;
using sim::MapScore;
using sim::Renderer;
using sim::Scorer;
using sim::SimFrame;
using sim::World;

std::unique_ptr<Mapper> NewMapper(bool with_matcher = true);

// The loop of LoopReenteredAfterHundredMetresIsFused.
World LoopWorld() {
  World world;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  const std::vector<std::string> classes = DefaultLandmarkClasses();
  // A 30 × 20 m rectangle (100 m), objects every 2.5 m on both walls.
  auto wall = [&](Eigen::Vector2d a, Eigen::Vector2d b, Eigen::Vector2d out) {
    const double len = (b - a).norm();
    for (double s = 0; s < len; s += 2.5) {
      const Eigen::Vector2d p = a + (b - a) * (s / len);
      for (double side : {-1.0, 1.0}) {
        const Eigen::Vector2d q = p + out * side * (2.0 + jitter(rng));
        world.Add(classes[rng() % classes.size()], Eigen::Vector3d(q.x(), q.y(), 1.0));
      }
    }
  };
  wall({0, 0}, {30, 0}, {0, 1});
  wall({30, 0}, {30, 20}, {1, 0});
  wall({30, 20}, {0, 20}, {0, 1});
  wall({0, 20}, {0, 0}, {1, 0});
  return world;
}

std::unique_ptr<Mapper> NewMapper(bool with_matcher) {
  Result<std::unique_ptr<Mapper>> m = Mapper::Create(sim::TestSettings());
  EXPECT_TRUE(m.ok());
  std::unique_ptr<Mapper> mapper = std::move(m).value();
  if (with_matcher) mapper->SetPlaceMatcher(std::make_unique<sim::LayoutPlaceMatcher>());
  return mapper;
}

// Random objects in a length × 8 m strip, same-class objects ≥ 2.5 m apart.
World RandomWorld(std::uint32_t seed, int count = 40, double length_m = 40.0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(0, length_m), uy(-4, 4), uz(0.3, 1.8);
  const std::vector<std::string> classes = DefaultLandmarkClasses();
  World w;
  for (int tries = 0; static_cast<int>(w.objects.size()) < count && tries < 10000; ++tries) {
    const std::string cls = classes[rng() % classes.size()];
    const Eigen::Vector3d p(ux(rng), uy(rng), uz(rng));
    if (std::abs(p.y()) < 1.2) continue;  // keep the lanes clear
    bool ok = true;
    for (const auto& o : w.objects) ok = ok && (o.p - p).norm() > (o.cls == cls ? 2.5 : 0.8);
    if (ok) w.Add(cls, p);
  }
  return w;
}

std::vector<SimFrame> RenderRun(Renderer& r, const std::vector<sim::SimPose>& poses, const std::string& robot,
                                const std::string& boot, int session, std::int64_t seq0 = 0) {
  std::vector<SimFrame> out;
  for (std::size_t k = 0; k < poses.size(); ++k) {
    out.push_back(r.Render(poses[k], robot, boot, seq0 + static_cast<std::int64_t>(k), session));
  }
  return out;
}

// Out along y = −0.6, back along y = +0.6: every object seen twice.
std::vector<sim::SimPose> OutAndBack() {
  return sim::Polyline({{-3, -0.6}, {43, -0.6}, {43, 0.6}, {-3, 0.6}}, 1.0, 10.0);
}

// Noise-free: exactly one node per object seen in ≥ m frames, and a layout
// equal to the world up to the component frame.
TEST(MapperTest, NoiseFreeWorldGivesOneNodePerObjectAndExactLayout) {
  for (std::uint32_t seed : {1u, 2u, 3u}) {
    World world = RandomWorld(seed);
    Renderer r(world, sim::SensorModel{}, seed);
    auto mapper = NewMapper();
    Scorer scorer;
    Drive(*mapper, RenderRun(r, OutAndBack(), "r1", "b1", 0), &scorer);
    const MapScore s = scorer.Score(mapper->graph());
    EXPECT_EQ(s.covered, s.qualifying) << "seed " << seed;
    EXPECT_EQ(s.duplicates, 0) << "seed " << seed;
    EXPECT_EQ(s.true_nodes, s.nodes) << "seed " << seed;
    EXPECT_EQ(scorer.WrongAssociations(mapper->graph()), 0) << "seed " << seed;
    // Layout: each component solved, compared to the world relative to its oldest node.
    ComponentLayouts layouts = mapper->layouts();
    for (ComponentId c : layouts.Components()) {
      ASSERT_TRUE(layouts.Solve(mapper->graph(), c).ok());
      const NodeId oldest{c.value};
      const int o0 = scorer.ObjectOf(mapper->graph(), oldest);
      ASSERT_GE(o0, 0);
      for (NodeId n : layouts.Members(c)) {
        const int obj = scorer.ObjectOf(mapper->graph(), n);
        ASSERT_GE(obj, 0);
        const Eigen::Vector3d expected = world.objects[obj].p - world.objects[o0].p;
        EXPECT_LT((*layouts.Position(n) - expected).norm(), 0.01) << "seed " << seed << " node " << n.value;
      }
    }
  }
}

// Realistic noise over 20 seeds: recall ≥ 95 %, precision ≥ 95 %, duplicates ≤ 3 %.
TEST(MapperTest, RealisticNoiseOverTwentySeedsMeetsQualityBars) {
  int qualifying = 0, covered = 0, nodes = 0, true_nodes = 0, duplicates = 0;
  for (std::uint32_t seed = 100; seed < 120; ++seed) {
    World world = RandomWorld(seed);
    Renderer r(world, sim::RealisticSensor(), seed);
    auto mapper = NewMapper();
    Scorer scorer;
    Drive(*mapper, RenderRun(r, OutAndBack(), "r1", "b1", 0), &scorer);
    const MapScore s = scorer.Score(mapper->graph());
    qualifying += s.qualifying;
    covered += s.covered;
    nodes += s.nodes;
    true_nodes += s.true_nodes;
    duplicates += s.duplicates;
    EXPECT_GE(s.recall(), 0.90) << "seed " << seed;
    if (s.duplicates > 0) std::printf("seed %u: %d duplicates of %d\n", seed, s.duplicates, s.covered);
  }
  const double recall = double(covered) / qualifying;
  const double precision = double(true_nodes) / nodes;
  const double dup = double(duplicates) / covered;
  RecordProperty("recall", std::to_string(recall));
  RecordProperty("precision", std::to_string(precision));
  RecordProperty("duplicates", std::to_string(dup));
  std::printf("realistic: recall %.3f precision %.3f duplicates %.3f (%d objects, %d nodes)\n", recall, precision,
              dup, qualifying, nodes);
  EXPECT_GE(recall, 0.95);
  EXPECT_GE(precision, 0.95);
  EXPECT_LE(dup, 0.03);
}

// A corridor of identical doors every 3 m, no odometry, 1 m/s, 1000 frames:
// no association ever jumps by a door spacing.
TEST(MapperTest, IdenticalDoorCorridorNeverJumpsByADoorSpacing) {
  World world;
  for (int k = 0; k <= 36; ++k) {
    world.Add("door", Eigen::Vector3d(3.0 * k, 1.5, 1.0));
    world.Add("door", Eigen::Vector3d(3.0 * k, -1.5, 1.0));
  }
  sim::SensorModel sensor = sim::RealisticSensor();
  sensor.false_rate = 0.0;
  Renderer r(world, sensor, 7);
  auto mapper = NewMapper();
  const auto poses = sim::Polyline({{-2, 0}, {108, 0}}, 1.0, 10.0);
  ASSERT_GE(poses.size(), 1000u);
  Scorer scorer;
  std::vector<MappingResult> results;
  std::vector<SimFrame> frames;
  for (std::size_t k = 0; k < 1000; ++k) frames.push_back(r.Render(poses[k], "r1", "b1", k, 0));
  Drive(*mapper, frames, &scorer, &results);
  // Every association lands on the node of the door it saw.
  EXPECT_EQ(scorer.WrongAssociations(mapper->graph()), 0);
  const MapScore s = scorer.Score(mapper->graph());
  EXPECT_LE(s.duplicate_rate(), 0.03);
  EXPECT_EQ(mapper->layouts().component_count(), 1u);
  // The pose never jumps: frame to frame it moves as the robot does, within
  // half a door spacing, and drifts less than one spacing over the run.
  int tracked = 0;
  double worst_step = 0.0;
  for (std::size_t k = 11; k < results.size(); ++k) {
    if (!results[k].pose || !results[k - 1].pose) continue;
    ++tracked;
    const double step = (results[k].pose->position - results[k - 1].pose->position).x();
    worst_step = std::max(worst_step, std::abs(step - (poses[k].p.x() - poses[k - 1].p.x())));
  }
  EXPECT_GE(tracked, 980);
  EXPECT_LT(worst_step, 1.5);
  const double drift = (results.back().pose->position - results[10].pose->position).x() -
                       (poses[999].p.x() - poses[10].p.x());
  std::printf("corridor: worst step error %.3f m, drift %.3f m over %.0f m, %d duplicates\n", worst_step, drift,
              poses[999].p.x() - poses[10].p.x(), s.duplicates);
  EXPECT_LT(std::abs(drift), 3.0);
}

// A hallway passing two steel zones (compass bias +12° and −15° within a few
// metres, as the generator's hallway has): objects first mapped from far
// away, with a small bias, are met again up close inside a zone. Tracking
// the bias across frames keeps them one node each; correcting each frame on
// its own (the same frames) leaves duplicates there.
TEST(MapperTest, SteelZoneHeadingBiasAddsNoDuplicates) {
  int dup_tracked = 0, dup_per_frame = 0, covered = 0, wrong = 0, associations = 0;
  for (std::uint32_t seed : {21u, 22u, 23u}) {
    World world;
    std::mt19937 rng(seed);
    const std::vector<std::string> classes = DefaultLandmarkClasses();
    std::uniform_real_distribution<double> jitter(-0.4, 0.4);
    for (double x = 1.0; x < 70.0; x += 2.0) {
      const double side = (static_cast<int>(x) / 2) % 2 == 0 ? 1.8 : -1.8;
      world.Add(rng() % 3 == 0 ? classes[rng() % classes.size()] : "door",
                Eigen::Vector3d(x + jitter(rng), side, 1.0));
    }
    sim::SensorModel sensor = sim::RealisticSensor();
    sensor.heading_sigma_deg = 1.0;
    sensor.max_range_m = 20.0;
    sensor.bias_zones = {{{20.0, 0.0}, 2.5, 12.0}, {{52.0, 1.0}, 3.0, -15.0}};
    const auto poses = sim::Polyline({{0, 0}, {70, 0}}, 1.0, 10.0);
    for (bool track : {true, false}) {
      Renderer r(world, sensor, seed);
      MapperOptions options;
      options.track_heading_bias = track;
      Result<std::unique_ptr<Mapper>> m = Mapper::Create(sim::TestSettings(), options);
      ASSERT_TRUE(m.ok());
      Scorer scorer;
      Drive(**m, RenderRun(r, poses, "r1", "b1", 0), &scorer);
      const MapScore s = scorer.Score((*m)->graph());
      (track ? dup_tracked : dup_per_frame) += s.duplicates;
      if (track) {
        covered += s.covered;
        wrong += scorer.WrongAssociations((*m)->graph());
        associations += scorer.Associations();
        EXPECT_GE(s.recall(), 0.9) << "seed " << seed;
      }
    }
  }
  std::printf("steel zones: %d duplicates tracked, %d per frame, of %d objects; %d of %d associations wrong\n",
              dup_tracked, dup_per_frame, covered, wrong, associations);
  EXPECT_LE(dup_tracked, covered / 50);  // ≤ 2 %
  EXPECT_GT(dup_per_frame, dup_tracked);
  EXPECT_LE(wrong, associations / 1000);  // ≤ 0.1 %
}

// A loop of one component re-entered after 100 m is fused: duplicates ≤ 3 %.
TEST(MapperTest, LoopReenteredAfterHundredMetresIsFused) {
  World world = LoopWorld();
  Renderer r(world, sim::RealisticSensor(), 12);
  auto mapper = NewMapper();
  const auto poses = sim::Polyline({{0, 0}, {30, 0}, {30, 20}, {0, 20}, {0, 0}, {30, 0}}, 1.0, 10.0);
  Scorer scorer;
  std::vector<MappingResult> results;
  Drive(*mapper, RenderRun(r, poses, "r1", "b1", 0), &scorer, &results);
  const MapScore s = scorer.Score(mapper->graph());
  std::printf("loop: %d objects, %d nodes, %d duplicates, recall %.3f\n", s.covered, s.nodes, s.duplicates, s.recall());
  EXPECT_LE(s.duplicate_rate(), 0.03);
  EXPECT_GE(s.recall(), 0.95);
  EXPECT_EQ(mapper->layouts().component_count(), 1u);
}

// The same loop with the real localization engine as the place matcher.
TEST(MapperTest, LoopClosesThroughTheLocalizer) {
  World world = LoopWorld();
  Renderer r(world, sim::RealisticSensor(), 12);
  auto mapper = NewMapper(false);
  mapper->SetPlaceMatcher(std::make_unique<LocalizerPlaceMatcher>());
  const auto poses = sim::Polyline({{0, 0}, {30, 0}, {30, 20}, {0, 20}, {0, 0}, {30, 0}}, 1.0, 10.0);
  Scorer scorer;
  Drive(*mapper, RenderRun(r, poses, "r1", "b1", 0), &scorer);
  const MapScore s = scorer.Score(mapper->graph());
  std::printf("loop (localizer): %d objects, %d nodes, %d duplicates, recall %.3f, precision %.3f\n", s.covered,
              s.nodes, s.duplicates, s.recall(), s.precision());
  EXPECT_LE(s.duplicate_rate(), 0.03);
  EXPECT_GE(s.recall(), 0.95);
  EXPECT_GE(s.precision(), 0.95);
}

// Loop-closure queries answered off the mapper's thread, as the server runs
// them (api/place_worker.h): here a thread answers each query while the
// mapper goes on, and the mapper applies an answer at the first frame of the
// session after it came back. The answers arrive whenever the thread gets to
// them, so how many frames late they are is not fixed; the loop still closes.
class ThreadedPlaceMatcher : public AsyncPlaceMatcher {
 public:
  ThreadedPlaceMatcher() : thread_([this] { Run(); }) {}
  ~ThreadedPlaceMatcher() override {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  bool Submit(std::uint64_t ticket, const Graph& graph, PlaceQuery query) override {
    std::lock_guard lock(mutex_);
    jobs_.push_back({ticket, graph, std::move(query)});
    ++submitted_;
    cv_.notify_one();
    return true;
  }
  std::vector<std::pair<std::uint64_t, Result<PlaceMatch>>> Finished() override {
    std::lock_guard lock(mutex_);
    std::vector<std::pair<std::uint64_t, Result<PlaceMatch>>> out;
    out.swap(done_);
    return out;
  }
  int submitted() {
    std::lock_guard lock(mutex_);
    return submitted_;
  }
  // Blocks until every submitted query has been answered: a test that must
  // not depend on how fast this machine runs the matcher waits here.
  void WaitIdle() {
    std::unique_lock lock(mutex_);
    idle_.wait(lock, [&] { return jobs_.empty() && !busy_; });
  }

 private:
  struct Job {
    std::uint64_t ticket;
    Graph graph;
    PlaceQuery query;
  };
  void Run() {
    for (;;) {
      Job job{0, Graph(), PlaceQuery()};
      {
        std::unique_lock lock(mutex_);
        cv_.wait(lock, [&] { return stop_ || !jobs_.empty(); });
        if (stop_) return;
        job = std::move(jobs_.front());
        jobs_.pop_front();
        busy_ = true;
      }
      // Its own index over the query's graph: what the server's maintainer
      // publishes, without the lag.
      auto index = WalkIndex::Build(job.graph);
      Result<PlaceMatch> answer = index.status();
      if (index.ok()) {
        auto shared = std::make_shared<const WalkIndex>(std::move(*index));
        LocalizerPlaceMatcher matcher([shared] { return shared; });
        answer = matcher.MatchUnframed(job.graph, job.query);
      }
      std::lock_guard lock(mutex_);
      done_.emplace_back(job.ticket, std::move(answer));
      busy_ = false;
      idle_.notify_all();
    }
  }
  std::mutex mutex_;
  std::condition_variable cv_, idle_;
  std::deque<Job> jobs_;
  std::vector<std::pair<std::uint64_t, Result<PlaceMatch>>> done_;
  int submitted_ = 0;
  bool busy_ = false;
  bool stop_ = false;
  std::thread thread_;
};

// The server's place worker cuts candidate regions from the published
// component frames instead of solving each (LocalizerPlaceMatcher with a
// FramesSource). Over frames solved from the same graph the answers are the
// ones solved regions give; over the same frames turned by 90° about z the
// regions no longer fit a query the heading places (±20°), so the frames are
// what the matcher reads.
TEST(MapperTest, PlaceMatcherCutsRegionsFromPublishedFrames) {
  World world = LoopWorld();
  Renderer r(world, sim::RealisticSensor(), 12);
  auto mapper = NewMapper(false);
  for (const SimFrame& f : RenderRun(r, sim::Polyline({{0, 0}, {30, 0}, {30, 20}, {0, 20}, {0, 0}}, 1.0, 10.0), "r1", "b1", 0)) {
    ASSERT_TRUE(mapper->ProcessFrame(f.frame).ok());
  }
  const Graph& graph = mapper->graph();
  auto built = WalkIndex::Build(graph);
  ASSERT_TRUE(built.ok());
  auto index = std::make_shared<const WalkIndex>(std::move(*built));
  auto solved_frames = SolveComponentFrames(graph);
  ASSERT_TRUE(solved_frames.ok());
  auto frames = std::make_shared<const ComponentFrames>(*solved_frames);
  auto turned = std::make_shared<ComponentFrames>(*solved_frames);
  for (auto& [node, p] : turned->positions) p = Eigen::Vector3d(-p.y(), p.x(), p.z());
  int frame_reads = 0;
  LocalizerPlaceMatcher solving([index] { return index; });
  LocalizerPlaceMatcher framed([index] { return index; }, [&] {
    ++frame_reads;
    return frames;
  });
  LocalizerPlaceMatcher turned_framed([index] { return index; }, [turned] { return turned; });
  const MapSettings settings = sim::TestSettings();
  int localized = 0, same = 0, turned_localized = 0, queries = 0;
  // A query every 5 m along the walls: the objects within 7 m, in world
  // coordinates (ENU, as a session's frame W is).
  for (const Eigen::Vector2d& at : {Eigen::Vector2d(5, 0), Eigen::Vector2d(15, 0), Eigen::Vector2d(25, 0),
                                    Eigen::Vector2d(30, 10), Eigen::Vector2d(20, 20), Eigen::Vector2d(10, 20),
                                    Eigen::Vector2d(0, 10)}) {
    PlaceQuery q;
    q.robot_p = Eigen::Vector3d(at.x(), at.y(), 0);
    for (const sim::SimObject& o : world.objects) {
      if ((o.p.head<2>() - at).norm() > 7.0) continue;
      q.items.push_back(PlaceQueryItem{settings.Classify(o.cls), "", o.p, NodeId{}});
    }
    ++queries;
    auto a = solving.MatchUnframed(graph, q);
    auto b = framed.MatchUnframed(graph, q);
    auto c = turned_framed.MatchUnframed(graph, q);
    ASSERT_TRUE(a.ok() && b.ok() && c.ok());
    if (a->outcome == PlaceOutcome::kLocalized) ++localized;
    if (a->outcome == b->outcome && a->anchor == b->anchor &&
        (a->anchor_p_robot - b->anchor_p_robot).norm() < 0.3) {
      ++same;
    }
    if (c->outcome == PlaceOutcome::kLocalized) ++turned_localized;
  }
  std::printf("framed regions: %d/%d localized solving, %d/%d the same answer framed, %d localized turned\n",
              localized, queries, same, queries, turned_localized);
  EXPECT_GE(localized, queries - 2);
  EXPECT_GE(same, queries - 1);
  EXPECT_EQ(frame_reads, queries);
  EXPECT_LE(turned_localized, 1);
}

TEST(MapperTest, LoopClosesWithQueriesAnsweredOffTheMappersThread) {
  World world = LoopWorld();
  Renderer r(world, sim::RealisticSensor(), 12);
  auto mapper = NewMapper(false);
  auto async = std::make_unique<ThreadedPlaceMatcher>();
  ThreadedPlaceMatcher* raw = async.get();
  mapper->SetAsyncPlaceMatcher(std::move(async));
  const auto poses = sim::Polyline({{0, 0}, {30, 0}, {30, 20}, {0, 20}, {0, 0}, {30, 0}}, 1.0, 10.0);
  Scorer scorer;
  int merged = 0;
  for (const SimFrame& f : RenderRun(r, poses, "r1", "b1", 0)) {
    auto res = mapper->ProcessFrame(f.frame);
    ASSERT_TRUE(res.ok()) << res.status().ToString();
    scorer.Record(f, *res);
    merged += static_cast<int>(res->merged.size());
    // A robot's next frame comes 0.1 s later: time for the answer.
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  const MapScore s = scorer.Score(mapper->graph());
  std::printf("loop (off-thread queries): %d objects, %d nodes, %d duplicates, %d merges, %d queries\n", s.covered,
              s.nodes, s.duplicates, merged, raw->submitted());
  EXPECT_GT(raw->submitted(), 0);
  EXPECT_GT(merged, 0);
  EXPECT_LE(s.duplicate_rate(), 0.03);
  EXPECT_GE(s.recall(), 0.95);
  EXPECT_GE(s.precision(), 0.95);
  EXPECT_EQ(mapper->layouts().component_count(), 1u);
}

// Intent: while the map sheds its background work (the server past
// capacity, MapRuntime), a session's loop-closure checks are at least
// loop_closure_shed_interval_s of its stamps apart; without shedding they
// come as often as loop_closure_min_interval_s and the answers allow. The
// loop still closes: no more duplicates than without. (Checks 3 s apart
// left 0 or 3 duplicates on this run, 12 s apart 32 of 80 objects.)
TEST(MapperTest, SheddingSpacesLoopClosureChecks) {
  World world = LoopWorld();
  Renderer r(world, sim::RealisticSensor(), 12);
  const std::vector<SimFrame> frames =
      RenderRun(r, sim::Polyline({{0, 0}, {30, 0}, {30, 20}, {0, 20}, {0, 0}, {30, 0}}, 1.0, 10.0), "r1", "b1", 0);
  const MapperOptions defaults;
  struct Run {
    std::vector<double> checks_at_s;
    MapScore score;
    int merged = 0;
  };
  auto run = [&](bool shed) {
    Run out;
    auto mapper = NewMapper(false);
    auto async = std::make_unique<ThreadedPlaceMatcher>();
    ThreadedPlaceMatcher* raw = async.get();
    mapper->SetAsyncPlaceMatcher(std::move(async));
    mapper->SetShedding(shed);
    EXPECT_EQ(mapper->shedding(), shed);
    Scorer scorer;
    for (const SimFrame& f : frames) {
      auto res = mapper->ProcessFrame(f.frame);
      EXPECT_TRUE(res.ok()) << res.status().ToString();
      if (!res.ok()) break;
      scorer.Record(f, *res);
      out.merged += static_cast<int>(res->merged.size());
      if (res->loop_closure_checked) out.checks_at_s.push_back(f.frame.stamp.seconds());
      // Each answer is back before the next frame, so the checks' count
      // depends on the spacing rule alone, not on the matcher's speed.
      raw->WaitIdle();
    }
    out.score = scorer.Score(mapper->graph());
    return out;
  };
  const Run shed = run(true), full = run(false);
  std::printf("loop-closure checks over %zu frames: %zu shedding (%d nodes, %d duplicates, %d merges), "
              "%zu not (%d nodes, %d duplicates, %d merges)\n",
              frames.size(), shed.checks_at_s.size(), shed.score.nodes, shed.score.duplicates, shed.merged,
              full.checks_at_s.size(), full.score.nodes, full.score.duplicates, full.merged);
  ASSERT_GE(shed.checks_at_s.size(), 2u);
  for (std::size_t k = 1; k < shed.checks_at_s.size(); ++k) {
    EXPECT_GE(shed.checks_at_s[k] - shed.checks_at_s[k - 1], defaults.loop_closure_shed_interval_s - 1e-6) << k;
  }
  double closest = 1e9;
  for (std::size_t k = 1; k < full.checks_at_s.size(); ++k) {
    closest = std::min(closest, full.checks_at_s[k] - full.checks_at_s[k - 1]);
  }
  EXPECT_LT(closest, defaults.loop_closure_shed_interval_s);
  EXPECT_GT(full.checks_at_s.size(), shed.checks_at_s.size() * 5 / 4);
  EXPECT_GT(shed.merged, 0);
  EXPECT_LE(shed.score.duplicates, full.score.duplicates);
  EXPECT_LE(shed.score.duplicate_rate(), 0.03);
}

// With the async matcher alone, relocalization is answered off the mapper's
// thread too: a second robot starting on robot r1's mapped loop hands its
// queries over, holds its tentatives while they are out, and ties into r1's
// component from an answer applied at a later frame — no component of its
// own, and its objects are r1's nodes.
TEST(MapperTest, NewSessionRelocalizesWithQueriesAnsweredOffTheMappersThread) {
  World world = LoopWorld();
  Renderer r(world, sim::RealisticSensor(), 12), r2(world, sim::RealisticSensor(), 13);
  auto mapper = NewMapper(false);
  auto async = std::make_unique<ThreadedPlaceMatcher>();
  ThreadedPlaceMatcher* raw = async.get();
  mapper->SetAsyncPlaceMatcher(std::move(async));
  auto drive = [&](const std::vector<SimFrame>& frames, std::vector<MappingResult>* out) {
    for (const SimFrame& f : frames) {
      auto res = mapper->ProcessFrame(f.frame);
      ASSERT_TRUE(res.ok()) << res.status().ToString();
      if (out) out->push_back(*res);
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  };
  drive(RenderRun(r, sim::Polyline({{0, 0}, {30, 0}, {30, 20}, {0, 20}, {0, 0}}, 1.0, 10.0), "r1", "b1", 0), nullptr);
  ASSERT_EQ(mapper->layouts().component_count(), 1u);
  const std::int64_t last_of_r1 = mapper->graph().max_id().value;
  const int before = raw->submitted();
  std::vector<MappingResult> results;
  drive(RenderRun(r2, sim::Polyline({{30, 0.5}, {30, 19.5}, {2, 19.5}}, 1.0, 10.0), "r2", "b2", 0), &results);
  std::size_t first_tracking = results.size(), tied_to_r1 = 0, associations = 0;
  for (std::size_t k = 0; k < results.size(); ++k) {
    if (results[k].state == SessionState::kTracking && first_tracking == results.size()) first_tracking = k;
    for (const auto& [det, node] : results[k].associations) {
      ++associations;
      tied_to_r1 += mapper->graph().Resolve(node).value <= last_of_r1;
    }
  }
  std::printf("r2: %d queries handed over, tracking from frame %zu, %zu of %zu associations to r1's nodes\n",
              raw->submitted() - before, first_tracking, tied_to_r1, associations);
  EXPECT_GT(raw->submitted(), before);             // r2's relocalization was handed over
  EXPECT_GT(first_tracking, 0u);                   // and answered at a later frame
  EXPECT_LT(first_tracking, results.size() / 4);   // early in its run
  EXPECT_GE(tied_to_r1, associations * 9 / 10);    // into r1's nodes, not a copy of them
  EXPECT_EQ(mapper->layouts().component_count(), 1u);
}

// The same loop with the matcher reading a published index that trails the
// graph, as the server runs it (api/map_runtime.h): here the index is rebuilt
// from the graph only every 10 frames (1 s of driving; the server's
// maintainer publishes every 0.5 s), so every match reads an index that
// misses up to a second of new nodes and may list nodes merged since.
TEST(MapperTest, LoopClosesAgainstAPublishedIndexThatTrailsTheGraph) {
  World world = LoopWorld();
  Renderer r(world, sim::RealisticSensor(), 12);
  auto mapper = NewMapper(false);
  std::shared_ptr<const WalkIndex> published;
  int reads = 0;
  mapper->SetPlaceMatcher(std::make_unique<LocalizerPlaceMatcher>([&] {
    ++reads;
    return published;
  }));
  const auto poses = sim::Polyline({{0, 0}, {30, 0}, {30, 20}, {0, 20}, {0, 0}, {30, 0}}, 1.0, 10.0);
  Scorer scorer;
  const std::vector<SimFrame> frames = RenderRun(r, poses, "r1", "b1", 0);
  int merged = 0;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    if (k % 10 == 0) {
      auto index = WalkIndex::Build(mapper->graph());
      ASSERT_TRUE(index.ok()) << index.status().ToString();
      published = std::make_shared<const WalkIndex>(std::move(*index));
    }
    auto res = mapper->ProcessFrame(frames[k].frame);
    ASSERT_TRUE(res.ok()) << res.status().ToString();
    scorer.Record(frames[k], *res);
    merged += static_cast<int>(res->merged.size());
  }
  const MapScore s = scorer.Score(mapper->graph());
  std::printf("loop (published index): %d objects, %d nodes, %d duplicates, recall %.3f, precision %.3f, %d merges, %d reads\n",
              s.covered, s.nodes, s.duplicates, s.recall(), s.precision(), merged, reads);
  EXPECT_GT(reads, 0);
  EXPECT_GT(merged, 0);  // the loop was closed by fusing the re-entered nodes
  EXPECT_LE(s.duplicate_rate(), 0.03);
  EXPECT_GE(s.recall(), 0.95);
  EXPECT_GE(s.precision(), 0.95);
  EXPECT_EQ(mapper->layouts().component_count(), 1u);
}

// Two robots driving side by side create no duplicates.
TEST(MapperTest, TwoRobotsSideBySideCreateNoDuplicates) {
  World world = RandomWorld(21);
  Renderer ra(world, sim::RealisticSensor(), 1), rb(world, sim::RealisticSensor(), 2);
  auto mapper = NewMapper();
  const auto pa = sim::Polyline({{-3, -0.6}, {43, -0.6}}, 1.0, 10.0);
  const auto pb = sim::Polyline({{-3, 0.6}, {43, 0.6}}, 1.0, 10.0);
  Scorer scorer;
  for (std::size_t k = 0; k < std::min(pa.size(), pb.size()); ++k) {
    const SimFrame fa = ra.Render(pa[k], "a", "boot-a", k, 0);
    const SimFrame fb = rb.Render(pb[k], "b", "boot-b", k, 0);
    for (const SimFrame* f : {&fa, &fb}) {
      auto res = mapper->ProcessFrame(f->frame);
      ASSERT_TRUE(res.ok()) << res.status().ToString();
      scorer.Record(*f, *res);
    }
  }
  const MapScore s = scorer.Score(mapper->graph());
  EXPECT_EQ(s.duplicates, 0);
  EXPECT_GE(s.recall(), 0.95);
  EXPECT_EQ(mapper->layouts().component_count(), 1u);
}

// Two components seen to overlap merge into one with no node lost.
TEST(MapperTest, OverlappingComponentsMergeWithNoNodeLost) {
  World world = RandomWorld(31, 80, 80.0);
  Renderer ra(world, sim::RealisticSensor(), 3), rb(world, sim::RealisticSensor(), 4);
  auto mapper = NewMapper();
  // Robot a maps the west end (sees x ≤ 30); robot b starts alone at the east
  // end facing west (sees x ≥ 35), then drives into a's part.
  Drive(*mapper, RenderRun(ra, sim::Polyline({{-3, -0.6}, {15, -0.6}}, 1.0, 10.0), "a", "boot-a", 0), nullptr);
  const std::size_t after_a = mapper->graph().max_id().value;
  std::vector<MappingResult> results;
  Drive(*mapper, RenderRun(rb, sim::Polyline({{83, 0.6}, {50, 0.6}}, 1.0, 10.0), "b", "boot-b", 0), nullptr);
  EXPECT_EQ(mapper->layouts().component_count(), 2u);
  Drive(*mapper, RenderRun(rb, sim::Polyline({{50, 0.6}, {2, 0.6}}, 1.0, 10.0, 33.0), "b", "boot-b", 1000), nullptr,
        &results);
  EXPECT_EQ(mapper->layouts().component_count(), 1u);
  // No node lost: every id ever handed out resolves to a live node.
  const Graph& g = mapper->graph();
  for (std::int64_t id = 1; id <= g.max_id().value; ++id) {
    EXPECT_TRUE(g.Resolve(NodeId{id}).valid()) << "node " << id;
  }
  EXPECT_GT(g.alias_count(), 0u);
  EXPECT_EQ(g.node_count() + g.alias_count(), static_cast<std::size_t>(g.max_id().value));
  bool merged = false;
  for (const MappingResult& r : results) merged = merged || !r.merged.empty();
  EXPECT_TRUE(merged);
  EXPECT_GT(static_cast<std::size_t>(g.max_id().value), after_a);
}

// A place matcher that answers one false LOCALIZED match — the query's
// first items paired with same-class nodes of the oldest component, at a
// made-up offset — for robot b's first query, then defers to the layout
// matcher: a new robot in a repeating place fooled once.
class FooledOnceMatcher : public PlaceMatcher {
 public:
  Result<PlaceMatch> Match(const Graph& graph, const ComponentLayouts& layouts, const PlaceQuery& query) override {
    if (fooled_ || query.items.size() < 3) return inner_.Match(graph, layouts, query);
    PlaceMatch m;
    m.component = ComponentId{1};
    m.q_to_component = Eigen::Vector3d(-40.0, 0.0, 0.0);
    for (std::size_t i = 0; i < query.items.size(); ++i) {
      for (NodeId n : layouts.Members(m.component)) {
        const Node* node = graph.FindNode(n);
        const bool used = std::any_of(m.pairs.begin(), m.pairs.end(), [&](const auto& p) { return p.second == n; });
        if (node && !used && node->class_id == query.items[i].class_id) {
          m.pairs.emplace_back(i, n);
          break;
        }
      }
    }
    if (m.pairs.size() < 3) return inner_.Match(graph, layouts, query);
    fooled_ = true;
    m.outcome = PlaceOutcome::kLocalized;
    m.score = 1.0;
    return m;
  }
  bool fooled() const { return fooled_; }
  void arm() { armed_ = true; fooled_ = !armed_; }

 private:
  sim::LayoutPlaceMatcher inner_;
  bool armed_ = false;
  bool fooled_ = true;  // not until arm()
};

// A NEW session's first tie waits for a second, consistent match: one false
// match (a new robot in a repeating place) ties nothing, and the robot maps
// its own part as a component of its own.
TEST(MapperTest, OneFalseMatchDoesNotTieANewSession) {
  World world = RandomWorld(31, 80, 80.0);
  Renderer ra(world, sim::RealisticSensor(), 3), rb(world, sim::RealisticSensor(), 4);
  Result<std::unique_ptr<Mapper>> created = Mapper::Create(sim::TestSettings());
  ASSERT_TRUE(created.ok());
  std::unique_ptr<Mapper> mapper = std::move(created).value();
  auto matcher = std::make_unique<FooledOnceMatcher>();
  FooledOnceMatcher* fooling = matcher.get();
  mapper->SetPlaceMatcher(std::move(matcher));
  Drive(*mapper, RenderRun(ra, sim::Polyline({{-3, -0.6}, {15, -0.6}}, 1.0, 10.0), "a", "boot-a", 0), nullptr);
  const std::int64_t last_of_a = mapper->graph().max_id().value;
  fooling->arm();
  std::vector<MappingResult> results;
  Drive(*mapper, RenderRun(rb, sim::Polyline({{83, 0.6}, {55, 0.6}}, 1.0, 10.0), "b", "boot-b", 0), nullptr, &results);
  ASSERT_TRUE(fooling->fooled());  // the false match was answered
  for (const MappingResult& r : results) {
    for (const auto& [det, node] : r.associations) {
      EXPECT_GT(mapper->graph().Resolve(node).value, last_of_a) << "robot b tied to robot a's node " << node.value;
    }
    EXPECT_TRUE(r.merged.empty());
  }
  EXPECT_EQ(mapper->layouts().component_count(), 2u);
}

// A place matcher that answers every loop-closure query (items that are map
// nodes) with a false, self-consistent LOCALIZED match inside the robot's own
// component, `shift` along x: each item paired with the same-class node
// nearest its own layout position + shift — a repeating place one period on.
class ShiftedPlaceMatcher : public PlaceMatcher {
 public:
  explicit ShiftedPlaceMatcher(double shift) : shift_(shift) {}
  Result<PlaceMatch> Match(const Graph& graph, const ComponentLayouts& layouts, const PlaceQuery& query) override {
    PlaceMatch m;
    for (std::size_t i = 0; i < query.items.size(); ++i) {
      const NodeId source = query.items[i].source;
      const std::optional<Eigen::Vector3d> p = layouts.Position(source);
      if (!source.valid() || !p) continue;
      const ComponentId c = layouts.ComponentOf(source);
      const Eigen::Vector3d target = *p + Eigen::Vector3d(shift_, 0.0, 0.0);
      NodeId best;
      double best_d = 2.0;
      for (NodeId n : layouts.Members(c)) {
        const Node* node = graph.FindNode(n);
        const std::optional<Eigen::Vector3d> q = layouts.Position(n);
        if (!node || !q || node->class_id != query.items[i].class_id) continue;
        if ((*q - target).norm() < best_d) {
          best_d = (*q - target).norm();
          best = n;
        }
      }
      if (!best.valid()) continue;
      m.component = c;
      m.q_to_component = *p - query.items[i].position + Eigen::Vector3d(shift_, 0.0, 0.0);
      m.pairs.emplace_back(i, best);
    }
    if (m.pairs.size() < 3) return PlaceMatch{};
    m.outcome = PlaceOutcome::kLocalized;
    m.score = 1.0;
    ++answered_;
    return m;
  }
  int answered() const { return answered_; }

 private:
  double shift_;
  int answered_ = 0;
};

// A loop closure inside one component is a drift correction: in a strip
// that repeats every 30 m, a match that would fuse nodes 30 m apart in a
// layout built along a 60 m out-and-back path (no drift of that size is
// possible over that path) changes nothing, however often it is confirmed.
// (Without the PlausibleDrift check of Mapper::LoopClosure the matches below
// fuse nodes one period apart.)
TEST(MapperTest, SameComponentLoopClosureNeedsAPlausibleDrift) {
  World world;
  for (const sim::SimObject& o : RandomWorld(51, 24, 30.0).objects) {
    world.Add(o.cls, o.p);
    world.Add(o.cls, o.p + Eigen::Vector3d(30.0, 0.0, 0.0));
  }
  Renderer r(world, sim::RealisticSensor(), 5);
  Result<std::unique_ptr<Mapper>> created = Mapper::Create(sim::TestSettings());
  ASSERT_TRUE(created.ok());
  std::unique_ptr<Mapper> mapper = std::move(created).value();
  auto matcher = std::make_unique<ShiftedPlaceMatcher>(30.0);
  ShiftedPlaceMatcher* shifted = matcher.get();
  mapper->SetPlaceMatcher(std::move(matcher));
  Scorer scorer;
  std::vector<MappingResult> results;
  Drive(*mapper, RenderRun(r, sim::Polyline({{-3, -0.6}, {63, -0.6}, {63, 0.6}, {-3, 0.6}}, 1.0, 10.0), "r1", "b1", 0),
        &scorer, &results);
  EXPECT_GT(shifted->answered(), 2);  // false matches were answered, and confirmed
  int merged = 0;
  for (const MappingResult& res : results) merged += static_cast<int>(res.merged.size());
  EXPECT_EQ(merged, 0);
  EXPECT_LE(scorer.WrongAssociations(mapper->graph()), scorer.Associations() / 1000);
}

// PathLengthWithin: the shortest path through the graph, bounded.
TEST(LoopClosureTest, PathLengthWithinFindsTheShortestBoundedPath) {
  Graph g;
  std::vector<NodeId> ids;
  for (int k = 0; k < 5; ++k) ids.push_back(g.AddNode(Node{}));
  auto edge = [&](int a, int b, double len) {
    Edge e;
    e.i = ids[static_cast<std::size_t>(a)];
    e.j = ids[static_cast<std::size_t>(b)];
    e.d = Eigen::Vector3d(len, 0.0, 0.0);
    ASSERT_TRUE(g.SetEdge(e).ok());
  };
  edge(0, 1, 3.0);
  edge(1, 2, 3.0);
  edge(0, 3, 10.0);
  edge(3, 2, 1.0);
  EXPECT_NEAR(*PathLengthWithin(g, ids[0], ids[2], 100.0, 100), 6.0, 1e-9);
  EXPECT_FALSE(PathLengthWithin(g, ids[0], ids[2], 5.0, 100).has_value());  // longer than the bound
  EXPECT_FALSE(PathLengthWithin(g, ids[0], ids[4], 100.0, 100).has_value());  // unreachable
  // 30 m apart in a layout, 6 m of path: implausible at 10 % per metre; 0.5 m is.
  EXPECT_FALSE(PlausibleDrift(g, ids[0], ids[2], 30.0, 3.0, 0.1));
  EXPECT_TRUE(PlausibleDrift(g, ids[0], ids[2], 0.5, 3.0, 0.1));
  EXPECT_TRUE(PlausibleDrift(g, ids[0], ids[4], 30.0, 3.0, 0.1));  // no path: nothing contradicts it
}

// A revisit re-associates instead of duplicating, and the session exposes its pose.
TEST(MapperTest, RevisitReassociatesAndSessionReportsPose) {
  World world = RandomWorld(41);
  Renderer r(world, sim::SensorModel{}, 5);
  auto mapper = NewMapper();
  Drive(*mapper, RenderRun(r, sim::Polyline({{-3, 0}, {43, 0}}, 1.0, 10.0), "r1", "b1", 0), nullptr);
  const std::size_t nodes = mapper->graph().node_count();
  // The same robot drives the same lane again in a new session.
  Drive(*mapper, RenderRun(r, sim::Polyline({{-3, 0}, {35, 0}}, 1.0, 10.0, 100.0), "r1", "b2", 0), nullptr);
  EXPECT_EQ(mapper->graph().node_count(), nodes);
  const auto info = mapper->FindSession("r1");
  ASSERT_TRUE(info.has_value());
  EXPECT_EQ(info->boot_id, "b2");
  EXPECT_EQ(info->state, SessionState::kTracking);
  ASSERT_TRUE(info->pose.has_value());
  EXPECT_LE(info->stg_size, kShortTermSize);
}

// After a restart sessions come back LOST; ResumeSession ties one again.
TEST(MapperTest, LoadFromRestoresLostSessionsAndResumeTiesThem) {
  World world = RandomWorld(51);
  Renderer r(world, sim::SensorModel{}, 6);
  auto mapper = NewMapper();
  Drive(*mapper, RenderRun(r, sim::Polyline({{-3, 0}, {20, 0}}, 1.0, 10.0), "r1", "b1", 0), nullptr);
  Graph copy = mapper->graph();
  auto restarted = NewMapper();
  ASSERT_TRUE(restarted->LoadFrom(copy, {RobotState{"r1", "b1", 229}}).ok());
  auto info = restarted->FindSession("r1");
  ASSERT_TRUE(info.has_value());
  EXPECT_EQ(info->state, SessionState::kLost);
  EXPECT_EQ(info->last_seq, 229);
  EXPECT_EQ(restarted->graph().node_count(), copy.node_count());
  EXPECT_FALSE(restarted->ResumeSession("nobody", NodeId{1}, Eigen::Vector3d::Zero()).ok());
  ASSERT_TRUE(restarted->ResumeSession("r1", NodeId{1}, Eigen::Vector3d(1, 0, 0)).ok());
  info = restarted->FindSession("r1");
  EXPECT_EQ(info->state, SessionState::kTracking);
  ASSERT_TRUE(info->pose.has_value());
  EXPECT_EQ(info->pose->anchor, NodeId{1});
  EXPECT_NEAR(info->pose->position.x(), 1.0, 1e-9);
}

// A frame that fails validation changes nothing and names the field.
TEST(MapperTest, InvalidFrameIsRefusedAndChangesNothing) {
  auto mapper = NewMapper();
  Frame f;
  f.robot_id = "r1";
  f.boot_id = "b1";
  f.attitude.compass_heading_deg = 0.0;
  Detection d;
  d.class_name = "door";
  d.score = 1.5;
  d.centre = Eigen::Vector3d(0, 0, 3);
  f.detections.push_back(d);
  auto r = mapper->ProcessFrame(f);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().field(), "/detections/0/score");
  EXPECT_FALSE(mapper->FindSession("r1").has_value());
}

// Dynamic classes are reported, never mapped; the frame's delta lists what changed.
TEST(MapperTest, DynamicClassesAreReportedAndDeltaListsNewNodes) {
  World world;
  world.Add("person", Eigen::Vector3d(4, 0.5, 1));
  world.Add("door", Eigen::Vector3d(5, 1.5, 1));
  world.Add("sign", Eigen::Vector3d(6, -1.5, 1));
  world.Add("plant", Eigen::Vector3d(7, 1.0, 0.5));
  Renderer r(world, sim::SensorModel{}, 8);
  auto mapper = NewMapper();
  std::vector<MappingResult> results;
  Drive(*mapper, RenderRun(r, sim::Polyline({{0, 0}, {1, 0}}, 1.0, 10.0), "r1", "b1", 0), nullptr, &results);
  EXPECT_EQ(mapper->graph().node_count(), 3u);
  std::size_t delta_nodes = 0, dynamic = 0;
  for (const MappingResult& res : results) {
    delta_nodes += res.new_nodes.size();
    dynamic += res.dynamic_detections.size();
    for (NodeId id : res.new_nodes) {
      const bool in_delta = std::any_of(res.delta.upserted_nodes.begin(), res.delta.upserted_nodes.end(),
                                        [&](const Node& n) { return n.id == id; });
      EXPECT_TRUE(in_delta);
    }
  }
  EXPECT_EQ(delta_nodes, 3u);
  EXPECT_EQ(dynamic, results.size());
}

}  // namespace
}  // namespace oltsm::core
