#include "storage/batch_codec.h"

#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <iterator>
#include <limits>
#include <memory>
#include <new>
#include <string>
#include <vector>

// Largest single operator-new request made on a thread while it tracks: shows
// that a hostile count fails before anything sized by it is reserved. The
// replacement forwards to malloc/free, as the default one does; the deletes
// stay out of line because GCC 12, once it inlines them, takes the pairing of
// a replaced operator new with free() for a mismatch (-Wmismatched-new-delete).
namespace {
thread_local bool t_track_new = false;
thread_local std::size_t t_largest_new = 0;
}  // namespace

void* operator new(std::size_t n) {
  if (t_track_new && n > t_largest_new) t_largest_new = n;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace oltsm::storage {
namespace {

using core::NodeId;

constexpr double kDenorm = std::numeric_limits<double>::denorm_min();

std::uint64_t Bits(double v) { return std::bit_cast<std::uint64_t>(v); }

// Strings with a NUL inside and multi-byte UTF-8, so nothing stops at '\0' or
// counts characters instead of bytes.
std::string Odd(const std::string& tag) { return tag + std::string("\0\xc3\xa9\xf0\x9f\xa4\x96", 8) + tag; }

core::Node MakeNode(int k) {
  core::Node n;
  n.id = NodeId{0x7FFF'FFFF'FFFF'0000 + k};
  n.class_id = core::ClassId{2'000'000'000 + k};
  n.colour = Odd("colour" + std::to_string(k));
  n.mean_score = k == 0 ? -0.0 : k == 1 ? kDenorm : 0.25 + k;
  n.observations = std::numeric_limits<std::int64_t>::max() - k;
  n.first_seen = core::Stamp{-1'700'000'000'123 - k, 999'999'999u - static_cast<std::uint32_t>(k)};
  n.last_seen = core::Stamp{1'700'000'000'456 + k, 123'456'789u + static_cast<std::uint32_t>(k)};
  n.first_robot = Odd("first" + std::to_string(k));
  n.last_robot = Odd("last" + std::to_string(k));
  n.existence_belief = k == 0 ? -kDenorm : 0.125 * k + 0.5;
  n.miss_passes = 1'000'000'000'000 + k;
  n.miss_sessions = -7 - k;
  n.state = core::NodeState::kRetired;
  n.extra_json = "{\"note\":\"" + Odd("x") + "\"}";
  return n;
}

core::Edge MakeEdge(int k) {
  core::Edge e;
  e.i = NodeId{0x4000'0000'0000'0000 + k};
  e.j = NodeId{0x4000'0000'0000'1000 + k};
  e.d = Eigen::Vector3d(-0.0, kDenorm, 1e308 - k);
  // Nine distinct entries, not symmetric, so any lost or swapped entry shows.
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) e.cov(r, c) = (r == 2 && c == 0) ? -0.0 : 1.0 + r * 3 + c + k / 1024.0;
  }
  e.n_obs = 40'000'000'000 + k;
  e.rejected = 3 + k;
  return e;
}

RobotRecord MakeRobot(int k) {
  RobotRecord r;
  r.robot_id = Odd("robot" + std::to_string(k));
  r.boot_id = Odd("boot" + std::to_string(k));
  r.last_seq = 0x0123'4567'89AB'CDEF + k;
  r.session_state = 3 + k;
  r.last_seen = core::Stamp{-42 - k, 7u + static_cast<std::uint32_t>(k)};
  r.pose_json = "{\"pose\":\"" + Odd("p") + "\"}";
  return r;
}

// A batch with every field of every record set away from its default.
WriteBatch MakeFullBatch(int seed) {
  WriteBatch b;
  for (int k = 0; k < 3; ++k) b.delta.upserted_nodes.push_back(MakeNode(seed * 10 + k));
  for (int k = 0; k < 4; ++k) b.delta.upserted_edges.push_back(MakeEdge(seed * 10 + k));
  b.delta.removed_edges = {{NodeId{0x7FFF'FFFF'FFFF'FFFE}, NodeId{0x7FFF'FFFF'FFFF'FFFF}}, {NodeId{5}, NodeId{9 + seed}}};
  b.delta.aliases = {{NodeId{-3}, NodeId{0x6000'0000'0000'0001 + seed}}};
  b.robots = {MakeRobot(seed), MakeRobot(seed + 1)};
  b.new_classes = {Odd("chair"), "", Odd("table" + std::to_string(seed))};
  b.layouts = {{core::ComponentId{0x7FFF'FFFF'0000'0000 + seed}, 0x1'0000'0000}, {core::ComponentId{2}, -1}};
  b.removed_layouts = {core::ComponentId{0x5555'5555'5555'5555}, core::ComponentId{-9 - seed}};
  return b;
}

void ExpectSameStamp(const core::Stamp& want, const core::Stamp& got) {
  EXPECT_EQ(want.sec, got.sec);
  EXPECT_EQ(want.nanosec, got.nanosec);
}

// Field by field; doubles by their bits, so -0.0 and denormals count.
void ExpectSameBatch(const WriteBatch& want, const WriteBatch& got) {
  ASSERT_EQ(want.delta.upserted_nodes.size(), got.delta.upserted_nodes.size());
  for (std::size_t k = 0; k < want.delta.upserted_nodes.size(); ++k) {
    SCOPED_TRACE("node " + std::to_string(k));
    const core::Node& w = want.delta.upserted_nodes[k];
    const core::Node& g = got.delta.upserted_nodes[k];
    EXPECT_EQ(w.id, g.id);
    EXPECT_EQ(w.class_id, g.class_id);
    EXPECT_EQ(w.colour, g.colour);
    EXPECT_EQ(Bits(w.mean_score), Bits(g.mean_score));
    EXPECT_EQ(w.observations, g.observations);
    ExpectSameStamp(w.first_seen, g.first_seen);
    ExpectSameStamp(w.last_seen, g.last_seen);
    EXPECT_EQ(w.first_robot, g.first_robot);
    EXPECT_EQ(w.last_robot, g.last_robot);
    EXPECT_EQ(Bits(w.existence_belief), Bits(g.existence_belief));
    EXPECT_EQ(w.miss_passes, g.miss_passes);
    EXPECT_EQ(w.miss_sessions, g.miss_sessions);
    EXPECT_EQ(w.state, g.state);
    EXPECT_EQ(w.extra_json, g.extra_json);
  }
  ASSERT_EQ(want.delta.upserted_edges.size(), got.delta.upserted_edges.size());
  for (std::size_t k = 0; k < want.delta.upserted_edges.size(); ++k) {
    SCOPED_TRACE("edge " + std::to_string(k));
    const core::Edge& w = want.delta.upserted_edges[k];
    const core::Edge& g = got.delta.upserted_edges[k];
    EXPECT_EQ(w.i, g.i);
    EXPECT_EQ(w.j, g.j);
    for (int r = 0; r < 3; ++r) {
      EXPECT_EQ(Bits(w.d(r)), Bits(g.d(r))) << "d(" << r << ")";
      for (int c = 0; c < 3; ++c) EXPECT_EQ(Bits(w.cov(r, c)), Bits(g.cov(r, c))) << "cov(" << r << "," << c << ")";
    }
    EXPECT_EQ(w.n_obs, g.n_obs);
    EXPECT_EQ(w.rejected, g.rejected);
  }
  EXPECT_EQ(want.delta.removed_edges, got.delta.removed_edges);
  EXPECT_EQ(want.delta.aliases, got.delta.aliases);
  ASSERT_EQ(want.robots.size(), got.robots.size());
  for (std::size_t k = 0; k < want.robots.size(); ++k) {
    SCOPED_TRACE("robot " + std::to_string(k));
    const RobotRecord& w = want.robots[k];
    const RobotRecord& g = got.robots[k];
    EXPECT_EQ(w.robot_id, g.robot_id);
    EXPECT_EQ(w.boot_id, g.boot_id);
    EXPECT_EQ(w.last_seq, g.last_seq);
    EXPECT_EQ(w.session_state, g.session_state);
    ExpectSameStamp(w.last_seen, g.last_seen);
    EXPECT_EQ(w.pose_json, g.pose_json);
  }
  EXPECT_EQ(want.new_classes, got.new_classes);
  ASSERT_EQ(want.layouts.size(), got.layouts.size());
  for (std::size_t k = 0; k < want.layouts.size(); ++k) {
    EXPECT_EQ(want.layouts[k].component, got.layouts[k].component) << "layout " << k;
    EXPECT_EQ(want.layouts[k].version, got.layouts[k].version) << "layout " << k;
  }
  EXPECT_EQ(want.removed_layouts, got.removed_layouts);
}

std::string Encode(const std::vector<WriteBatch>& batches) {
  std::string out;
  EncodeBatches(batches, out);
  return out;
}

// Decodes a copy of `bytes` in a heap block of exactly its size, so a
// sanitizer build sees any read past the end.
core::Result<std::vector<WriteBatch>> DecodeExact(std::string_view bytes) {
  std::unique_ptr<char[]> copy(new char[bytes.size()]);
  if (!bytes.empty()) std::memcpy(copy.get(), bytes.data(), bytes.size());
  return DecodeBatches(std::string_view(copy.get(), bytes.size()));
}

void AppendU32(std::string& s, std::uint32_t v) { s.append(reinterpret_cast<const char*>(&v), sizeof v); }

// Every field, odd strings and odd doubles included, survives a round trip.
TEST(BatchCodecTest, RoundTripKeepsEveryField) {
  const WriteBatch batch = MakeFullBatch(1);
  const auto decoded = DecodeBatches(Encode({batch}));
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  ASSERT_EQ(decoded->size(), 1u);
  ExpectSameBatch(batch, (*decoded)[0]);
}

// Batches keep their order and their boundaries in one payload.
TEST(BatchCodecTest, SeveralBatchesInOnePayload) {
  std::vector<WriteBatch> batches = {MakeFullBatch(1), WriteBatch{}, MakeFullBatch(2), MakeFullBatch(3)};
  batches[3].delta.upserted_nodes.clear();
  batches[3].robots.clear();
  const auto decoded = DecodeBatches(Encode(batches));
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  ASSERT_EQ(decoded->size(), batches.size());
  for (std::size_t k = 0; k < batches.size(); ++k) {
    SCOPED_TRACE("batch " + std::to_string(k));
    ExpectSameBatch(batches[k], (*decoded)[k]);
  }
}

// No batches is a valid payload: the version byte and a zero count.
TEST(BatchCodecTest, EmptyVectorOfBatches) {
  const std::string payload = Encode({});
  EXPECT_EQ(payload, std::string("\x01\x00\x00\x00\x00", 5));
  const auto decoded = DecodeBatches(payload);
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  EXPECT_TRUE(decoded->empty());
}

// EncodeBatches appends; it leaves what `out` held alone.
TEST(BatchCodecTest, EncodeAppends) {
  std::string out = "head";
  EncodeBatches({MakeFullBatch(1)}, out);
  EXPECT_EQ(out.substr(0, 4), "head");
  EXPECT_EQ(out.substr(4), Encode({MakeFullBatch(1)}));
}

// The byte layout of batch_codec.h, pinned: a change here must be a new version.
TEST(BatchCodecTest, LayoutIsPinned) {
  WriteBatch b;
  b.delta.removed_edges = {{NodeId{1}, NodeId{0x0102030405060708}}};
  b.new_classes = {"ab"};
  b.layouts = {{core::ComponentId{-1}, 2}};
  b.removed_layouts = {core::ComponentId{3}};
  static const char kWant[] =
      "\x01" "\x01\x00\x00\x00"                      // version, 1 batch
      "\x00\x00\x00\x00" "\x00\x00\x00\x00"          // no nodes, no edges
      "\x01\x00\x00\x00"                             // 1 removed edge
      "\x01\x00\x00\x00\x00\x00\x00\x00" "\x08\x07\x06\x05\x04\x03\x02\x01"
      "\x00\x00\x00\x00" "\x00\x00\x00\x00"          // no aliases, no robots
      "\x01\x00\x00\x00" "\x02\x00\x00\x00" "ab"     // 1 class: "ab"
      "\x01\x00\x00\x00"                             // 1 layout
      "\xff\xff\xff\xff\xff\xff\xff\xff" "\x02\x00\x00\x00\x00\x00\x00\x00"
      "\x01\x00\x00\x00" "\x03\x00\x00\x00\x00\x00\x00\x00";  // 1 removed layout
  EXPECT_EQ(Encode({b}), std::string(kWant, sizeof kWant - 1));
}

// A frame as the ingest path writes it (8 nodes with short strings, 23 edges,
// one robot with a 150-byte pose) is about 4 KiB.
TEST(BatchCodecTest, EncodedSizeOfTypicalFrame) {
  WriteBatch b;
  for (int k = 0; k < 8; ++k) {
    core::Node n;
    n.id = NodeId{1000 + k};
    n.class_id = core::ClassId{k};
    n.colour = "red";
    n.first_robot = n.last_robot = "robot-07";
    b.delta.upserted_nodes.push_back(n);
  }
  for (int k = 0; k < 23; ++k) b.delta.upserted_edges.push_back(MakeEdge(k));
  RobotRecord r;
  r.robot_id = "robot-07";
  r.boot_id = "6f1c2d3e-4b5a-4978-8c9d-0e1f2a3b4c5d";
  r.pose_json = std::string(150, 'p');
  b.robots = {r};
  // 5 header + 8 counts * 4 + 8 nodes * (93 + 3 + 8 + 8) + 23 edges * 128
  // + robot (36 + 8 + 36 + 150).
  const std::string payload = Encode({b});
  EXPECT_EQ(payload.size(), 5u + 32u + 8u * 112u + 23u * 128u + 230u);
  EXPECT_TRUE(DecodeBatches(payload).ok());
}

// Every proper prefix of a valid payload is DataLoss, never a crash.
TEST(BatchCodecTest, EveryTruncationIsDataLoss) {
  const std::string payload = Encode({MakeFullBatch(1), MakeFullBatch(2)});
  for (std::size_t len = 0; len < payload.size(); ++len) {
    const auto decoded = DecodeExact(std::string_view(payload).substr(0, len));
    ASSERT_FALSE(decoded.ok()) << "prefix of " << len << " bytes decoded";
    ASSERT_EQ(decoded.error().code(), core::StatusCode::kDataLoss) << len;
  }
}

// Any single corrupted byte decodes or is DataLoss, never a crash (the journal's
// CRC catches corruption; this is the codec's own line of defence).
TEST(BatchCodecTest, CorruptedBytesNeverCrash) {
  const std::string payload = Encode({MakeFullBatch(1)});
  for (std::size_t at = 0; at < payload.size(); ++at) {
    for (int v : {0x00, 0x7F, 0xFF}) {
      std::string bad = payload;
      bad[at] = static_cast<char>(v);
      const auto decoded = DecodeExact(bad);
      if (!decoded.ok()) {
        ASSERT_EQ(decoded.error().code(), core::StatusCode::kDataLoss) << at;
      }
    }
  }
}

// Hostile counts and lengths fail on the bytes left, before anything they
// size is allocated.
TEST(BatchCodecTest, HugeCountsAreDataLossWithoutAllocating) {
  std::vector<std::string> hostile;
  {
    std::string p("\x01", 1);
    AppendU32(p, 0xFFFFFFFFu);  // batches
    hostile.push_back(p);
  }
  const char* const counts[] = {"nodes", "edges", "removed_edges", "aliases", "robots", "classes", "layouts",
                                "removed_layouts"};
  for (std::size_t slot = 0; slot < std::size(counts); ++slot) {
    std::string p("\x01", 1);
    AppendU32(p, 1);
    for (std::size_t k = 0; k < slot; ++k) AppendU32(p, 0);
    AppendU32(p, 0xFFFFFFFFu);
    p.append(256, '\0');  // some bytes, far fewer than the count needs
    hostile.push_back(p);
  }
  {
    std::string p("\x01", 1);
    AppendU32(p, 1);
    AppendU32(p, 0);
    AppendU32(p, 0);
    AppendU32(p, 0);
    AppendU32(p, 0);
    AppendU32(p, 0);
    AppendU32(p, 1);            // one class
    AppendU32(p, 0xFFFFFFFFu);  // of 4 GiB
    p.append(64, 'x');
    hostile.push_back(p);
  }
  for (std::size_t k = 0; k < hostile.size(); ++k) {
    t_largest_new = 0;
    t_track_new = true;
    const auto decoded = DecodeBatches(hostile[k]);
    t_track_new = false;
    ASSERT_FALSE(decoded.ok()) << "payload " << k;
    EXPECT_EQ(decoded.error().code(), core::StatusCode::kDataLoss) << k;
    EXPECT_LT(t_largest_new, 64u * 1024u) << "payload " << k << ": " << decoded.error().message();
  }
}

// A valid payload followed by anything is refused, not silently cut.
TEST(BatchCodecTest, TrailingBytesAreDataLoss) {
  for (const std::string& tail : {std::string(1, '\0'), std::string("junk")}) {
    const auto decoded = DecodeBatches(Encode({MakeFullBatch(1)}) + tail);
    ASSERT_FALSE(decoded.ok());
    EXPECT_EQ(decoded.error().code(), core::StatusCode::kDataLoss);
    EXPECT_NE(decoded.error().message().find("trailing"), std::string::npos) << decoded.error().message();
  }
}

// Only version 1 is read; a newer (or garbled) version byte is refused.
TEST(BatchCodecTest, WrongVersionIsDataLoss) {
  std::string payload = Encode({MakeFullBatch(1)});
  ASSERT_EQ(payload[0], '\x01');
  for (char v : {'\x00', '\x02', '\xff'}) {
    payload[0] = v;
    const auto decoded = DecodeBatches(payload);
    ASSERT_FALSE(decoded.ok());
    EXPECT_EQ(decoded.error().code(), core::StatusCode::kDataLoss);
    EXPECT_NE(decoded.error().message().find("version"), std::string::npos) << decoded.error().message();
  }
}

// A node state other than active (0) or retired (1) is refused.
TEST(BatchCodecTest, InvalidNodeStateIsDataLoss) {
  WriteBatch b;
  core::Node n;  // empty strings: the state byte sits at a fixed offset
  n.state = core::NodeState::kRetired;
  b.delta.upserted_nodes = {n};
  std::string payload = Encode({b});
  // version + batch count + node count, then the node up to its state:
  // id, class, colour len, score, observations, 2 stamps, 2 robot lens,
  // belief, miss_passes, miss_sessions.
  constexpr std::size_t kStateAt = 1 + 4 + 4 + 8 + 4 + 4 + 8 + 8 + 12 + 12 + 4 + 4 + 8 + 8 + 8;
  ASSERT_EQ(payload[kStateAt], '\x01');
  payload[kStateAt] = '\x02';
  const auto decoded = DecodeBatches(payload);
  ASSERT_FALSE(decoded.ok());
  EXPECT_EQ(decoded.error().code(), core::StatusCode::kDataLoss);
  EXPECT_NE(decoded.error().message().find("node.state"), std::string::npos) << decoded.error().message();
}

// The bit-at-a-time definition of CRC-32C, to check the tables against.
std::uint32_t ReferenceCrc32c(std::string_view bytes) {
  std::uint32_t crc = 0xFFFFFFFFu;
  for (unsigned char c : bytes) {
    crc ^= c;
    for (int bit = 0; bit < 8; ++bit) crc = (crc & 1u) ? (crc >> 1) ^ 0x82F63B78u : crc >> 1;
  }
  return ~crc;
}

// Published check values: the CRC catalogue's, and RFC 3720 (iSCSI) B.4.
TEST(BatchCodecTest, Crc32cKnownAnswers) {
  EXPECT_EQ(Crc32c("123456789"), 0xE3069283u);
  EXPECT_EQ(Crc32c(""), 0u);
  EXPECT_EQ(Crc32c(std::string(32, '\0')), 0x8A9136AAu);
  EXPECT_EQ(Crc32c(std::string(32, '\xff')), 0x62A8AB43u);
  std::string ascending;
  for (int k = 0; k < 32; ++k) ascending.push_back(static_cast<char>(k));
  EXPECT_EQ(Crc32c(ascending), 0x46DD794Eu);
}

// Continuing a CRC over a split gives the CRC of the whole, at every split,
// and the 8-byte path agrees with the bitwise definition at every length.
TEST(BatchCodecTest, Crc32cContinuesAndMatchesReference) {
  const std::string data = Encode({MakeFullBatch(1)}).substr(0, 100);
  for (std::size_t len = 0; len <= data.size(); ++len) {
    const std::string_view whole = std::string_view(data).substr(0, len);
    ASSERT_EQ(Crc32c(whole), ReferenceCrc32c(whole)) << len;
    for (std::size_t cut = 0; cut <= len; ++cut) {
      ASSERT_EQ(Crc32c(whole.substr(cut), Crc32c(whole.substr(0, cut))), Crc32c(whole)) << len << " " << cut;
    }
  }
  // Odd start addresses take the same path as aligned ones.
  EXPECT_EQ(Crc32c(std::string_view(data).substr(1, 64)), ReferenceCrc32c(std::string_view(data).substr(1, 64)));
}

}  // namespace
}  // namespace oltsm::storage
