#pragma once
// The binary form of WriteBatch that the map store's journal records carry,
// and the CRC-32C that checks each record.
//
// Payload layout, version 1. Integers are fixed-width little-endian, doubles
// are their IEEE-754 bits (so -0.0, denormals and NaN payloads round-trip),
// str = u32 byte length + bytes, vec<T> = u32 count + elements.
//
//   payload = u8 version (1), vec<batch>
//   batch   = vec<node> upserted_nodes, vec<edge> upserted_edges,
//             vec<pair> removed_edges, vec<pair> aliases, vec<robot> robots,
//             vec<str> new_classes, vec<layout> layouts,
//             vec<i64> removed_layouts (component ids)
//   node    = i64 id, i32 class_id, str colour, f64 mean_score,
//             i64 observations, stamp first_seen, stamp last_seen,
//             str first_robot, str last_robot, f64 existence_belief,
//             i64 miss_passes, i64 miss_sessions, u8 state (0 active,
//             1 retired), str extra_json
//   edge    = i64 i, i64 j, f64 d[3], f64 cov[9] (column-major, Eigen's
//             storage order), i64 n_obs, i64 rejected
//   pair    = i64 first, i64 second (node ids)
//   robot   = str robot_id, str boot_id, i64 last_seq, i32 session_state,
//             stamp last_seen, str pose_json
//   layout  = i64 component, i64 version
//   stamp   = i64 sec, u32 nanosec
//
// Never reorder or reinterpret the fields of a version: journals written by
// older binaries must still replay. A change of layout is a new version byte.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"
#include "storage/write_batch.h"

namespace oltsm::storage {

// The format version that EncodeBatches writes and DecodeBatches accepts.
inline constexpr std::uint8_t kBatchCodecVersion = 1;

// Appends the encoding of `batches` to `out` (the payload of one journal
// record). Grows `out` once, to the exact size.
void EncodeBatches(const std::vector<WriteBatch>& batches, std::string& out);

// Decodes a payload written by EncodeBatches. DataLoss on anything malformed:
// an unknown version, truncation, a count larger than the bytes left could
// hold, an invalid enum value, trailing bytes. Safe on hostile input: never
// reads out of bounds and never allocates more than the input could describe.
[[nodiscard]] core::Result<std::vector<WriteBatch>> DecodeBatches(std::string_view payload);

// CRC-32C (Castagnoli; reflected polynomial 0x82F63B78, init and xorout
// 0xFFFFFFFF) of `bytes`. Pass a previous result as `crc` to continue it:
// Crc32c(b, Crc32c(a)) == Crc32c(a + b).
std::uint32_t Crc32c(std::string_view bytes, std::uint32_t crc = 0);

}  // namespace oltsm::storage
