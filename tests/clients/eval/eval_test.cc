#include "clients/eval/evaluation.h"

#include <unistd.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "clients/dataset/generator.h"
#include "clients/eval/alignment.h"
#include "clients/eval/report.h"
#include "clients/eval/scoring.h"

namespace oltsm::eval {
namespace {

// ------------------------------------------------------------- scoring

// The hand-computed case of the header: 6 queries, 5 whose place is in the map.
std::vector<ScoredQuery> HandCase() {
  return {
      {true, 0.9, true, true},    // accepted at ≤ 0.9, correct
      {true, 0.8, false, true},   // accepted, wrong place
      {true, 0.7, true, true},    // correct
      {false, 0.95, true, true},  // AMBIGUOUS: never accepted, however high its score
      {false, 0.0, false, true},  // NOT_LOCALIZED
      {true, 0.6, true, false},   // correct, but its place is not in the map
  };
}

// Precision and recall at each threshold match the hand computation.
TEST(ScoringTest, PrCurveMatchesHandComputation) {
  const std::vector<PrPoint> c = PrCurve(HandCase());
  ASSERT_EQ(c.size(), 4u);
  const double expected[4][3] = {{0.9, 1.0, 0.2}, {0.8, 0.5, 0.2}, {0.7, 2.0 / 3.0, 0.4}, {0.6, 0.75, 0.4}};
  for (int i = 0; i < 4; ++i) {
    EXPECT_DOUBLE_EQ(c[i].threshold, expected[i][0]) << i;
    EXPECT_NEAR(c[i].precision, expected[i][1], 1e-12) << i;
    EXPECT_NEAR(c[i].recall, expected[i][2], 1e-12) << i;
  }
}

// AP by step integration: 0.2·1 + 0.2·(2/3) = 1/3.
TEST(ScoringTest, AveragePrecisionIsStepIntegration) {
  EXPECT_NEAR(AveragePrecision(HandCase()), 0.2 * 1.0 + 0.2 * (2.0 / 3.0), 1e-12);
}

// An AMBIGUOUS answer counts for neither precision nor recall.
TEST(ScoringTest, AmbiguousIsNotAccepted) {
  const OperatingPoint op = AtThreshold(HandCase(), 0.0);
  EXPECT_EQ(op.accepted, 4);
  EXPECT_EQ(op.correct, 3);
  EXPECT_EQ(op.correct_in_map, 2);
  EXPECT_EQ(op.in_map, 5);
  EXPECT_NEAR(op.recall, 0.4, 1e-12);
}

// The operating threshold is the smallest one that keeps the precision target.
TEST(ScoringTest, OperatingThresholdIsSmallestMeetingTarget) {
  const Calibration strict = ChooseOperatingThreshold(HandCase(), 0.95);
  EXPECT_TRUE(strict.target_met);
  EXPECT_DOUBLE_EQ(strict.threshold, 0.9);
  EXPECT_NEAR(strict.base.recall, 0.2, 1e-12);
  const Calibration loose = ChooseOperatingThreshold(HandCase(), 0.7);
  EXPECT_DOUBLE_EQ(loose.threshold, 0.6);
  EXPECT_NEAR(loose.base.precision, 0.75, 1e-12);
}

// Tied scores enter together; an unreachable target accepts nothing.
TEST(ScoringTest, TiesAndUnreachableTarget) {
  const std::vector<ScoredQuery> tied = {{true, 0.5, true, true}, {true, 0.5, false, true}};
  ASSERT_EQ(PrCurve(tied).size(), 1u);
  EXPECT_DOUBLE_EQ(PrCurve(tied)[0].precision, 0.5);
  const Calibration c = ChooseOperatingThreshold(tied, 0.95);
  EXPECT_FALSE(c.target_met);
  EXPECT_EQ(c.base.accepted, 0);
  EXPECT_EQ(AtThreshold(tied, c.threshold).accepted, 0);
}

// ----------------------------------------------------------- alignment

// A layout turned by 30° and shifted is brought back exactly.
TEST(AlignmentTest, RecoversYawAndTranslation) {
  const std::vector<Eigen::Vector3d> map = {{0, 0, 0}, {4, 0, 1}, {4, 3, 0.5}, {-2, 5, 2}};
  const Eigen::Matrix3d R = Eigen::AngleAxisd(30.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d t(10, -3, 0.25);
  std::vector<Eigen::Vector3d> world;
  for (const auto& p : map) world.push_back(R * p + t);
  auto fit = FitYawTranslation(map, world);
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  EXPECT_NEAR(fit->yaw_rad, 30.0 * M_PI / 180.0, 1e-9);
  EXPECT_NEAR((fit->t - t).norm(), 0.0, 1e-9);
  EXPECT_NEAR(fit->rmse_m, 0.0, 1e-9);
  EXPECT_FALSE(FitYawTranslation({map[0]}, {world[0]}).ok());
}

// ---------------------------------------------------------- evaluation

// Sessions from a folder, cut to the first `max_frames` frames, recording
// every load; a "poisoned" session comes back with its truth garbled.
class RecordingSource : public SessionSource {
 public:
  RecordingSource(std::string dir, std::size_t max_frames) : inner_(std::move(dir)), max_frames_(max_frames) {}
  core::Result<SessionData> Load(const std::string& name) override {
    loads.push_back(name);
    auto s = inner_.Load(name);
    if (!s.ok()) return s;
    if (s->truth.size() > max_frames_) {
      s->truth.resize(max_frames_);
      s->frame_lines.resize(max_frames_);
    }
    if (poison_positions.count(name)) {
      for (TruthFrame& t : s->truth) t.position += Eigen::Vector3d(0, 25.0, 0);
    }
    if (poison_detections.count(name)) {
      for (TruthFrame& t : s->truth) {
        for (std::int64_t& o : t.detection_objects) o = o == 0 ? 0 : o + 1;  // every detection tied to a wrong object
      }
    }
    return s;
  }
  std::vector<std::string> loads;
  std::set<std::string> poison_positions, poison_detections;

 private:
  DirectorySessionSource inner_;
  std::size_t max_frames_;
};

class EvaluationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // CTest runs each test in its own process, in parallel: one dataset
    // directory per process.
    dir_ = std::string(OLTSM_TEST_TMP) + "/hallway-eval-" + std::to_string(::getpid());
    std::filesystem::remove_all(dir_);
    dataset::GenerateOptions g;
    g.world = "hallway";
    g.seed = 7;
    g.out_dir = dir_;
    g.sessions = {"LH0", "LH2"};  // same direction: the first 20 s overlap
    g.max_duration_s = 15.0;
    ASSERT_TRUE(dataset::GenerateDataset(g).ok());
  }
  EvalOptions Options(std::vector<std::string> queries) const {
    EvalOptions o;
    o.base = "LH0";
    o.queries = std::move(queries);
    o.max_queries_per_session = 5;
    return o;
  }
  static std::string dir_;
};
std::string EvaluationTest::dir_;

// The operating thresholds come from the base session alone: the same with
// no query session, with one, and with one whose truth is garbled; and every
// query session is read only after calibration.
TEST_F(EvaluationTest, OperatingThresholdNeverReadsAQuerySession) {
  auto world = LoadWorld(dir_);
  ASSERT_TRUE(world.ok()) << world.status().ToString();
  RecordingSource alone(dir_, 150), with_query(dir_, 150), poisoned(dir_, 150);
  poisoned.poison_positions.insert("LH2");
  poisoned.poison_detections.insert("LH2");
  auto a = RunEvaluation(*world, alone, Options({}));
  auto b = RunEvaluation(*world, with_query, Options({"LH2"}));
  auto c = RunEvaluation(*world, poisoned, Options({"LH2"}));
  ASSERT_TRUE(a.ok() && b.ok() && c.ok()) << a.status().ToString() << b.status().ToString() << c.status().ToString();
  EXPECT_EQ(alone.loads, std::vector<std::string>{"LH0"});
  for (const std::string& method : a->methods) {
    EXPECT_EQ(a->calibration.at(method).threshold, b->calibration.at(method).threshold) << method;
    EXPECT_EQ(a->calibration.at(method).threshold, c->calibration.at(method).threshold) << method;
    EXPECT_EQ(a->calibration.at(method).base.accepted, c->calibration.at(method).base.accepted) << method;
  }
  const std::vector<std::string> order = {"load:LH0", "calibrated", "load:LH2"};
  EXPECT_EQ(b->trace, order);
  // The garbled truth did reach the query scoring (the test can fail).
  const auto& clean = b->localization.at(kOurs).at("LH2").outcomes;
  const auto& bad = c->localization.at(kOurs).at("LH2").outcomes;
  ASSERT_EQ(clean.size(), bad.size());
  int differ = 0;
  for (std::size_t i = 0; i < clean.size(); ++i) differ += clean[i].correct != bad[i].correct || clean[i].in_map != bad[i].in_map;
  EXPECT_GT(differ, 0);
}

// Components are aligned with the mapping ground truth: garbling the query
// session's detection truth changes which places count as "in the map" but
// not a single position error; garbling the base session's moves them.
TEST_F(EvaluationTest, AlignmentUsesTheMappingGroundTruth) {
  auto world = LoadWorld(dir_);
  ASSERT_TRUE(world.ok());
  RecordingSource clean(dir_, 150), query_garbled(dir_, 150), base_garbled(dir_, 150);
  query_garbled.poison_detections.insert("LH2");
  base_garbled.poison_detections.insert("LH0");
  auto a = RunEvaluation(*world, clean, Options({"LH2"}));
  auto b = RunEvaluation(*world, query_garbled, Options({"LH2"}));
  auto c = RunEvaluation(*world, base_garbled, Options({"LH2"}));
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_GT(a->mapping.node_precision, 0.5);
  EXPECT_LT(a->mapping.layout_rmse_m, 1.0);
  int judged = 0;
  for (const std::string& method : a->methods) {
    const auto& x = a->localization.at(method).at("LH2").outcomes;
    const auto& y = b->localization.at(method).at("LH2").outcomes;
    ASSERT_EQ(x.size(), y.size());
    for (std::size_t i = 0; i < x.size(); ++i) {
      EXPECT_EQ(x[i].error_m, y[i].error_m) << method << " query " << i;
      judged += x[i].error_m >= 0;
    }
  }
  EXPECT_GT(judged, 0);
  // Base detections tied to the wrong objects: nodes lose their class or
  // align to the neighbouring object, so the mapping scores get worse.
  EXPECT_TRUE(c->mapping.node_precision < a->mapping.node_precision ||
              c->mapping.layout_rmse_m > a->mapping.layout_rmse_m + 0.5)
      << c->mapping.node_precision << " " << c->mapping.layout_rmse_m;
}

// report.json has the fixed layout; a report missing a key fails the check.
TEST_F(EvaluationTest, ReportFollowsTheLayout) {
  auto world = LoadWorld(dir_);
  ASSERT_TRUE(world.ok());
  RecordingSource source(dir_, 150);
  auto r = RunEvaluation(*world, source, Options({"LH2"}));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  nlohmann::json j = ReportToJson(*r);
  EXPECT_TRUE(ValidateReportLayout(j).ok()) << ValidateReportLayout(j).ToString();
  EXPECT_EQ(j["base"], "LH0");
  EXPECT_EQ(j["localization"][kOurs]["LH2"]["queries"].get<int>(),
            static_cast<int>(r->localization.at(kOurs).at("LH2").outcomes.size()));
  nlohmann::json broken = j;
  broken["localization"][kXView]["LH2"].erase("auc");
  EXPECT_EQ(ValidateReportLayout(broken).field(), "/localization/xview/LH2/auc");
  broken = j;
  broken["mapping"].erase("layout_rmse_m");
  EXPECT_FALSE(ValidateReportLayout(broken).ok());
  // In process, and says so; a report claiming server mode needs the
  // server's block (its URL and its map's numbers).
  EXPECT_EQ(j["mode"], "in_process");
  broken = j;
  broken["mode"] = "server";
  EXPECT_EQ(ValidateReportLayout(broken).field(), "/server");
  broken["server"] = {{"url", "http://127.0.0.1:1"}, {"mapping", j["mapping"]}};
  EXPECT_TRUE(ValidateReportLayout(broken).ok()) << ValidateReportLayout(broken).ToString();
  broken["server"]["mapping"].erase("nodes");
  EXPECT_EQ(ValidateReportLayout(broken).field(), "/server/mapping/nodes");
  const std::string svg = PrCurvesSvg(*r);
  EXPECT_NE(svg.find("<svg"), std::string::npos);
  EXPECT_NE(svg.find("LH2"), std::string::npos);
}

// Ours alone (`--no-baselines`): the report keeps the fixed layout, the
// baselines empty and marked as not run.
TEST_F(EvaluationTest, ReportWithoutBaselinesKeepsTheLayout) {
  auto world = LoadWorld(dir_);
  ASSERT_TRUE(world.ok());
  RecordingSource source(dir_, 150);
  EvalOptions o = Options({"LH2"});
  o.max_queries_per_session = 2;
  o.baselines = false;
  auto r = RunEvaluation(*world, source, o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  nlohmann::json j = ReportToJson(*r);
  EXPECT_TRUE(ValidateReportLayout(j).ok()) << ValidateReportLayout(j).ToString();
  EXPECT_TRUE(j["localization"][kXView].empty());
  EXPECT_EQ(j["parameters"][kHistogram]["not_run"], true);
  EXPECT_EQ(j["localization"][kOurs]["LH2"]["queries"].get<int>(), 2);
}

// Windows end every 1 m of travel and reach back at most 5 m and 64 frames.
TEST(WindowTest, OneWindowPerMetreOfTravel) {
  SessionData s;
  for (int i = 0; i < 101; ++i) {  // 10 m at 0.1 m per frame
    TruthFrame t;
    t.position = Eigen::Vector3d(0.1 * i, 0, 0);
    s.truth.push_back(t);
    s.frame_lines.push_back("{}");
  }
  EvalOptions o;
  const std::vector<Window> w = QueryWindows(s, o);
  ASSERT_GE(w.size(), 9u);
  EXPECT_LE(w.size(), 10u);
  for (const Window& x : w) {
    const double back = s.truth[x.last].position.x() - s.truth[x.first].position.x();
    EXPECT_LE(back, 5.0 + 1e-9);
    EXPECT_LE(x.last - x.first + 1, 64u);
  }
  EXPECT_NEAR(s.truth[w.back().last].position.x() - s.truth[w.back().first].position.x(), 5.0, 0.11);
}

}  // namespace
}  // namespace oltsm::eval
