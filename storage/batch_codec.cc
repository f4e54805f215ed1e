#include "storage/batch_codec.h"

#include <array>
#include <bit>
#include <cassert>
#include <cstddef>
#include <cstring>
#include <limits>
#include <string>
#include <utility>

namespace oltsm::storage {

namespace {

// Fixed-width fields are memcpy'd as they sit in memory, which is the format's
// byte order only on a little-endian machine with IEEE doubles.
static_assert(std::endian::native == std::endian::little, "the batch codec assumes a little-endian host");
static_assert(std::numeric_limits<double>::is_iec559, "the batch codec stores IEEE-754 doubles");

// Smallest encoding of each element (every string empty). A count is checked
// against these before anything is reserved, so a hostile count fails
// instead of allocating.
constexpr std::size_t kStrMin = 4;
constexpr std::size_t kStampBytes = 8 + 4;
constexpr std::size_t kNodeMin = 8 + 4 + kStrMin + 8 + 8 + 2 * kStampBytes + 2 * kStrMin + 8 + 8 + 8 + 1 + kStrMin;
constexpr std::size_t kEdgeBytes = 8 + 8 + 3 * 8 + 9 * 8 + 8 + 8;
constexpr std::size_t kPairBytes = 8 + 8;
constexpr std::size_t kRobotMin = 2 * kStrMin + 8 + 4 + kStampBytes + kStrMin;
constexpr std::size_t kLayoutBytes = 8 + 8;
constexpr std::size_t kComponentBytes = 8;
constexpr std::size_t kBatchMin = 8 * 4;  // eight empty vectors

// A length or count as written; a vector or string of 4 GiB cannot reach a
// journal record, so this is a programmer error, not input.
std::uint32_t Len(std::size_t n) {
  assert(n <= std::numeric_limits<std::uint32_t>::max());
  return static_cast<std::uint32_t>(n);
}

// The two sinks of the Put* functions below. Running the same Put* code
// through both keeps the size and the bytes in step, so Writer can write
// through a raw pointer into storage grown once to the exact size.
class Sizer {
 public:
  void U8(std::uint8_t) { size_ += 1; }
  void U32(std::uint32_t) { size_ += 4; }
  void I32(std::int32_t) { size_ += 4; }
  void I64(std::int64_t) { size_ += 8; }
  void F64(double) { size_ += 8; }
  void Bytes(const void*, std::size_t n) { size_ += n; }
  std::size_t size() const { return size_; }

 private:
  std::size_t size_ = 0;
};

class Writer {
 public:
  explicit Writer(char* p) : p_(p) {}
  void U8(std::uint8_t v) { Bytes(&v, sizeof v); }
  void U32(std::uint32_t v) { Bytes(&v, sizeof v); }
  void I32(std::int32_t v) { Bytes(&v, sizeof v); }
  void I64(std::int64_t v) { Bytes(&v, sizeof v); }
  void F64(double v) { Bytes(&v, sizeof v); }
  void Bytes(const void* b, std::size_t n) {
    std::memcpy(p_, b, n);
    p_ += n;
  }
  char* pos() const { return p_; }

 private:
  char* p_;
};

template <typename Sink>
void PutStr(Sink& s, const std::string& v) {
  s.U32(Len(v.size()));
  s.Bytes(v.data(), v.size());
}

template <typename Sink>
void PutStamp(Sink& s, const core::Stamp& t) {
  s.I64(t.sec);
  s.U32(t.nanosec);
}

template <typename Sink>
void PutNode(Sink& s, const core::Node& n) {
  s.I64(n.id.value);
  s.I32(n.class_id.value);
  PutStr(s, n.colour);
  s.F64(n.mean_score);
  s.I64(n.observations);
  PutStamp(s, n.first_seen);
  PutStamp(s, n.last_seen);
  PutStr(s, n.first_robot);
  PutStr(s, n.last_robot);
  s.F64(n.existence_belief);
  s.I64(n.miss_passes);
  s.I64(n.miss_sessions);
  s.U8(static_cast<std::uint8_t>(n.state));
  PutStr(s, n.extra_json);
}

template <typename Sink>
void PutEdge(Sink& s, const core::Edge& e) {
  s.I64(e.i.value);
  s.I64(e.j.value);
  // Plain Vector3d / Matrix3d are contiguous, column-major.
  s.Bytes(e.d.data(), 3 * sizeof(double));
  s.Bytes(e.cov.data(), 9 * sizeof(double));
  s.I64(e.n_obs);
  s.I64(e.rejected);
}

template <typename Sink>
void PutPairs(Sink& s, const std::vector<std::pair<core::NodeId, core::NodeId>>& pairs) {
  s.U32(Len(pairs.size()));
  for (const auto& [a, b] : pairs) {
    s.I64(a.value);
    s.I64(b.value);
  }
}

template <typename Sink>
void PutRobot(Sink& s, const RobotRecord& r) {
  PutStr(s, r.robot_id);
  PutStr(s, r.boot_id);
  s.I64(r.last_seq);
  s.I32(static_cast<std::int32_t>(r.session_state));
  PutStamp(s, r.last_seen);
  PutStr(s, r.pose_json);
}

template <typename Sink>
void PutBatch(Sink& s, const WriteBatch& b) {
  s.U32(Len(b.delta.upserted_nodes.size()));
  for (const core::Node& n : b.delta.upserted_nodes) PutNode(s, n);
  s.U32(Len(b.delta.upserted_edges.size()));
  for (const core::Edge& e : b.delta.upserted_edges) PutEdge(s, e);
  PutPairs(s, b.delta.removed_edges);
  PutPairs(s, b.delta.aliases);
  s.U32(Len(b.robots.size()));
  for (const RobotRecord& r : b.robots) PutRobot(s, r);
  s.U32(Len(b.new_classes.size()));
  for (const std::string& c : b.new_classes) PutStr(s, c);
  s.U32(Len(b.layouts.size()));
  for (const LayoutRecord& l : b.layouts) {
    s.I64(l.component.value);
    s.I64(l.version);
  }
  s.U32(Len(b.removed_layouts.size()));
  for (const core::ComponentId& c : b.removed_layouts) s.I64(c.value);
}

template <typename Sink>
void PutPayload(Sink& s, const std::vector<WriteBatch>& batches) {
  s.U8(kBatchCodecVersion);
  s.U32(Len(batches.size()));
  for (const WriteBatch& b : batches) PutBatch(s, b);
}

// Reads fixed-width fields off the payload. The first failure is kept and
// moves the cursor to the end, so every later read fails too and returns
// zero; callers check ok() once per element instead of after every field.
class Reader {
 public:
  explicit Reader(std::string_view in) : begin_(in.data()), p_(in.data()), end_(in.data() + in.size()) {}

  bool ok() const { return status_.ok(); }
  const core::Status& status() const { return status_; }
  std::size_t left() const { return static_cast<std::size_t>(end_ - p_); }
  std::size_t offset() const { return static_cast<std::size_t>(p_ - begin_); }

  std::uint8_t U8(const char* what) { return Fixed<std::uint8_t>(what); }
  std::uint32_t U32(const char* what) { return Fixed<std::uint32_t>(what); }
  std::int32_t I32(const char* what) { return Fixed<std::int32_t>(what); }
  std::int64_t I64(const char* what) { return Fixed<std::int64_t>(what); }
  double F64(const char* what) { return Fixed<double>(what); }

  void Raw(void* dst, std::size_t n, const char* what) {
    if (left() < n) return Truncated(n, what);
    std::memcpy(dst, p_, n);
    p_ += n;
  }

  // A vector count, refused when `count` elements of at least `min_bytes`
  // each cannot fit in what is left; 0 after a failure.
  std::uint32_t Count(std::size_t min_bytes, const char* what) {
    const std::size_t at = offset();
    const std::uint32_t n = U32(what);
    if (static_cast<std::uint64_t>(n) * min_bytes > left()) {
      Fail(std::string(what) + " " + std::to_string(n) + " at offset " + std::to_string(at) + " needs at least " +
           std::to_string(static_cast<std::uint64_t>(n) * min_bytes) + " bytes, " + std::to_string(left()) +
           " left");
      return 0;
    }
    return n;
  }

  void Str(std::string& dst, const char* what) {
    const std::size_t at = offset();
    const std::uint32_t n = U32(what);
    if (n > left()) {
      return Fail(std::string(what) + " length " + std::to_string(n) + " at offset " + std::to_string(at) +
                  " exceeds the " + std::to_string(left()) + " bytes left");
    }
    dst.assign(p_, n);
    p_ += n;
  }

  core::Stamp Stamp(const char* what) {
    core::Stamp t;
    t.sec = I64(what);
    t.nanosec = U32(what);
    return t;
  }

  void Fail(std::string message) {
    if (ok()) status_ = core::DataLoss("batch payload: " + std::move(message));
    p_ = end_;
  }

 private:
  template <typename T>
  T Fixed(const char* what) {
    T v{};
    Raw(&v, sizeof v, what);
    return v;
  }

  void Truncated(std::size_t n, const char* what) {
    Fail("truncated: " + std::string(what) + " at offset " + std::to_string(offset()) + " needs " +
         std::to_string(n) + " bytes, " + std::to_string(left()) + " left");
  }

  const char* begin_;
  const char* p_;
  const char* end_;
  core::Status status_;
};

void GetNode(Reader& r, core::Node& n) {
  n.id.value = r.I64("node.id");
  n.class_id.value = r.I32("node.class_id");
  r.Str(n.colour, "node.colour");
  n.mean_score = r.F64("node.mean_score");
  n.observations = r.I64("node.observations");
  n.first_seen = r.Stamp("node.first_seen");
  n.last_seen = r.Stamp("node.last_seen");
  r.Str(n.first_robot, "node.first_robot");
  r.Str(n.last_robot, "node.last_robot");
  n.existence_belief = r.F64("node.existence_belief");
  n.miss_passes = r.I64("node.miss_passes");
  n.miss_sessions = r.I64("node.miss_sessions");
  const std::size_t state_at = r.offset();
  const std::uint8_t state = r.U8("node.state");
  if (state > static_cast<std::uint8_t>(core::NodeState::kRetired)) {
    r.Fail("invalid node.state " + std::to_string(state) + " at offset " + std::to_string(state_at));
  }
  n.state = static_cast<core::NodeState>(state);
  r.Str(n.extra_json, "node.extra_json");
}

void GetEdge(Reader& r, core::Edge& e) {
  e.i.value = r.I64("edge.i");
  e.j.value = r.I64("edge.j");
  r.Raw(e.d.data(), 3 * sizeof(double), "edge.d");
  r.Raw(e.cov.data(), 9 * sizeof(double), "edge.cov");
  e.n_obs = r.I64("edge.n_obs");
  e.rejected = r.I64("edge.rejected");
}

void GetPairs(Reader& r, std::vector<std::pair<core::NodeId, core::NodeId>>& pairs, const char* what) {
  const std::uint32_t n = r.Count(kPairBytes, what);
  pairs.reserve(n);
  for (std::uint32_t k = 0; k < n && r.ok(); ++k) {
    const std::int64_t a = r.I64(what);
    const std::int64_t b = r.I64(what);
    pairs.emplace_back(core::NodeId{a}, core::NodeId{b});
  }
}

void GetRobot(Reader& r, RobotRecord& rec) {
  r.Str(rec.robot_id, "robot.robot_id");
  r.Str(rec.boot_id, "robot.boot_id");
  rec.last_seq = r.I64("robot.last_seq");
  rec.session_state = r.I32("robot.session_state");
  rec.last_seen = r.Stamp("robot.last_seen");
  r.Str(rec.pose_json, "robot.pose_json");
}

void GetBatch(Reader& r, WriteBatch& b) {
  const std::uint32_t nodes = r.Count(kNodeMin, "upserted_nodes count");
  b.delta.upserted_nodes.reserve(nodes);
  for (std::uint32_t k = 0; k < nodes && r.ok(); ++k) GetNode(r, b.delta.upserted_nodes.emplace_back());

  const std::uint32_t edges = r.Count(kEdgeBytes, "upserted_edges count");
  b.delta.upserted_edges.reserve(edges);
  for (std::uint32_t k = 0; k < edges && r.ok(); ++k) GetEdge(r, b.delta.upserted_edges.emplace_back());

  GetPairs(r, b.delta.removed_edges, "removed_edges");
  GetPairs(r, b.delta.aliases, "aliases");

  const std::uint32_t robots = r.Count(kRobotMin, "robots count");
  b.robots.reserve(robots);
  for (std::uint32_t k = 0; k < robots && r.ok(); ++k) GetRobot(r, b.robots.emplace_back());

  const std::uint32_t classes = r.Count(kStrMin, "new_classes count");
  b.new_classes.reserve(classes);
  for (std::uint32_t k = 0; k < classes && r.ok(); ++k) r.Str(b.new_classes.emplace_back(), "new_classes");

  const std::uint32_t layouts = r.Count(kLayoutBytes, "layouts count");
  b.layouts.reserve(layouts);
  for (std::uint32_t k = 0; k < layouts && r.ok(); ++k) {
    LayoutRecord& l = b.layouts.emplace_back();
    l.component.value = r.I64("layout.component");
    l.version = r.I64("layout.version");
  }

  const std::uint32_t removed = r.Count(kComponentBytes, "removed_layouts count");
  b.removed_layouts.reserve(removed);
  for (std::uint32_t k = 0; k < removed && r.ok(); ++k) {
    b.removed_layouts.push_back(core::ComponentId{r.I64("removed_layouts")});
  }
}

// CRC-32C tables for slicing-by-8: kCrcTables[0] is the classic byte table;
// kCrcTables[k][b] is the CRC of byte b followed by k zero bytes, so eight
// lookups advance the CRC by eight bytes at once.
constexpr std::uint32_t kCrc32cPoly = 0x82F63B78u;  // Castagnoli, reflected

constexpr std::array<std::array<std::uint32_t, 256>, 8> MakeCrcTables() {
  std::array<std::array<std::uint32_t, 256>, 8> t{};
  for (std::uint32_t b = 0; b < 256; ++b) {
    std::uint32_t c = b;
    for (int bit = 0; bit < 8; ++bit) c = (c & 1u) ? (c >> 1) ^ kCrc32cPoly : c >> 1;
    t[0][b] = c;
  }
  for (std::size_t k = 1; k < 8; ++k) {
    for (std::size_t b = 0; b < 256; ++b) t[k][b] = (t[k - 1][b] >> 8) ^ t[0][t[k - 1][b] & 0xFFu];
  }
  return t;
}

constexpr auto kCrcTables = MakeCrcTables();
static_assert(kCrcTables[0][1] == 0xF26B8303u, "CRC-32C table");

}  // namespace

void EncodeBatches(const std::vector<WriteBatch>& batches, std::string& out) {
  Sizer sizer;
  PutPayload(sizer, batches);
  const std::size_t start = out.size();
  out.resize(start + sizer.size());
  Writer writer(out.data() + start);
  PutPayload(writer, batches);
  assert(writer.pos() == out.data() + out.size());
}

core::Result<std::vector<WriteBatch>> DecodeBatches(std::string_view payload) {
  Reader r(payload);
  const std::uint8_t version = r.U8("version");
  if (!r.ok()) return core::DataLoss("batch payload: empty (no version byte)");
  if (version != kBatchCodecVersion) {
    return core::DataLoss("batch payload: unsupported version " + std::to_string(version) + " (this binary reads " +
                          std::to_string(kBatchCodecVersion) + ")");
  }
  std::vector<WriteBatch> batches;
  const std::uint32_t n = r.Count(kBatchMin, "batch count");
  batches.reserve(n);
  for (std::uint32_t k = 0; k < n && r.ok(); ++k) GetBatch(r, batches.emplace_back());
  if (!r.ok()) return r.status();
  if (r.left() != 0) {
    return core::DataLoss("batch payload: " + std::to_string(r.left()) + " trailing bytes at offset " +
                          std::to_string(r.offset()));
  }
  return batches;
}

std::uint32_t Crc32c(std::string_view bytes, std::uint32_t crc) {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  std::size_t n = bytes.size();
  crc = ~crc;
  while (n >= 8) {
    // Little-endian load: the low byte is the first in the stream.
    std::uint64_t w;
    std::memcpy(&w, p, 8);
    w ^= crc;
    crc = kCrcTables[7][w & 0xFF] ^ kCrcTables[6][(w >> 8) & 0xFF] ^ kCrcTables[5][(w >> 16) & 0xFF] ^
          kCrcTables[4][(w >> 24) & 0xFF] ^ kCrcTables[3][(w >> 32) & 0xFF] ^ kCrcTables[2][(w >> 40) & 0xFF] ^
          kCrcTables[1][(w >> 48) & 0xFF] ^ kCrcTables[0][w >> 56];
    p += 8;
    n -= 8;
  }
  while (n-- > 0) crc = (crc >> 8) ^ kCrcTables[0][(crc ^ *p++) & 0xFFu];
  return ~crc;
}

}  // namespace oltsm::storage
