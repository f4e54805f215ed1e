// The redo log's files on their own (storage/redo_log.h): what recovery
// returns after appends, torn tails, corrupt records and file switches.

#include "storage/redo_log.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "tests/storage/test_util.h"

namespace oltsm::storage {
namespace {

std::string Payload(std::int64_t k, std::size_t bytes = 100) {
  std::string p(bytes, '\0');
  for (std::size_t i = 0; i < bytes; ++i) p[i] = static_cast<char>((k * 131 + static_cast<std::int64_t>(i)) & 0xFF);
  return p;
}

// A map file for the log's files to sit beside (the VFS gives a new log file
// the map file's mode, so the map file must exist).
std::string NewDb() {
  const std::string db = testing::FreshDir() + "/m.oltsm";
  std::ofstream(db).put('\0');
  return db;
}

std::vector<RedoLog::Record> Recover(const std::string& db, std::int64_t after,
                                     std::int64_t rotate = 1 << 20) {
  std::vector<RedoLog::Record> out;
  auto log = RedoLog::Open(db, "", after, rotate, &out);
  EXPECT_TRUE(log.ok()) << log.status().ToString();
  return out;
}

void ExpectRevisions(const std::vector<RedoLog::Record>& got, std::int64_t first, std::int64_t last) {
  ASSERT_EQ(static_cast<std::int64_t>(got.size()), last - first + 1);
  for (std::int64_t k = first; k <= last; ++k) {
    const RedoLog::Record& r = got[static_cast<std::size_t>(k - first)];
    EXPECT_EQ(r.revision, k);
    EXPECT_EQ(r.payload, Payload(k, r.payload.size())) << "record " << k;
  }
}

void AppendRange(RedoLog& log, std::int64_t first, std::int64_t last, std::size_t bytes = 100) {
  for (std::int64_t k = first; k <= last; ++k) ASSERT_TRUE(log.Append(k, Payload(k, bytes)).ok());
}

TEST(RedoLogTest, RecoversWhatWasAppendedAfterTheGivenRevision) {
  const std::string db = NewDb();
  {
    auto log = RedoLog::Open(db, "", 0, 1 << 20, nullptr);
    ASSERT_TRUE(log.ok()) << log.status().ToString();
    AppendRange(**log, 1, 20);
  }  // closed without Reset: a crash
  ExpectRevisions(Recover(db, 0), 1, 20);
  ExpectRevisions(Recover(db, 12), 13, 20);  // the map file holds up to 12
  EXPECT_TRUE(Recover(db, 20).empty());
}

// A record larger than one write of the VFS (128 KiB) comes back whole.
TEST(RedoLogTest, LargeRecordsRoundTrip) {
  const std::string db = NewDb();
  {
    auto log = RedoLog::Open(db, "", 0, 1 << 30, nullptr);
    ASSERT_TRUE(log.ok()) << log.status().ToString();
    AppendRange(**log, 1, 3, 3 << 20);
  }
  ExpectRevisions(Recover(db, 0), 1, 3);
}

// A torn last record, and a record whose bytes changed, end what recovery
// returns: nothing after them was ever acknowledged.
TEST(RedoLogTest, StopsAtATornOrCorruptRecord) {
  const std::string db = NewDb();
  {
    auto log = RedoLog::Open(db, "", 0, 1 << 20, nullptr);
    ASSERT_TRUE(log.ok()) << log.status().ToString();
    AppendRange(**log, 1, 10);
  }
  const std::string file = RedoLog::FileNames(db)[0];
  const auto size = std::filesystem::file_size(file);
  std::filesystem::resize_file(file, size - 7);  // record 10 torn
  ExpectRevisions(Recover(db, 0), 1, 9);
  {
    std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(4 * (20 + 100) + 20 + 50);  // a payload byte of record 5
    f.put('\x5A');
  }
  ExpectRevisions(Recover(db, 0), 1, 4);
}

// The appender switches files once one holds the rotation size and the other
// is empty; Release empties a file only when the map file holds all of it,
// in place (the next appends overwrite it from its start, and recovery never
// takes the old records left behind); recovery reads both, oldest first.
TEST(RedoLogTest, SwitchesFilesAndReleasesFoldedOnesInPlace) {
  const std::string db = NewDb();
  const auto names = RedoLog::FileNames(db);
  const std::int64_t rotate = 10 * 120;  // ten records of 100 bytes
  auto log = RedoLog::Open(db, "", 0, rotate, nullptr);
  ASSERT_TRUE(log.ok()) << log.status().ToString();
  AppendRange(**log, 1, 10);
  AppendRange(**log, 11, 15);  // to the second file
  EXPECT_EQ(std::filesystem::file_size(names[0]), 10u * 120);
  EXPECT_EQ(std::filesystem::file_size(names[1]), 5u * 120);
  EXPECT_EQ((*log)->bytes(), 15 * 120);
  ExpectRevisions(Recover(db, 0, rotate), 1, 15);
  (*log)->Release(9);  // record 10 not yet folded: kept
  EXPECT_EQ((*log)->bytes(), 15 * 120);
  (*log)->Release(12);
  EXPECT_EQ((*log)->bytes(), 5 * 120);
  EXPECT_EQ(std::filesystem::file_size(names[0]), 10u * 120);  // emptied in place
  ExpectRevisions(Recover(db, 12, rotate), 13, 15);
  AppendRange(**log, 16, 20);  // the second file reaches the size; the first is empty: back to it
  AppendRange(**log, 21, 22);  // over records 1 and 2
  EXPECT_EQ(std::filesystem::file_size(names[0]), 10u * 120);
  EXPECT_EQ(std::filesystem::file_size(names[1]), 10u * 120);
  EXPECT_EQ((*log)->bytes(), 12 * 120);
  // Records 3..10 still lie after 21 and 22: they do not continue them.
  ExpectRevisions(Recover(db, 12, rotate), 13, 22);
  (*log)->Release(20);  // the second file, folded
  ExpectRevisions(Recover(db, 20, rotate), 21, 22);
  (*log)->Reset();
  EXPECT_EQ((*log)->bytes(), 0);
  EXPECT_TRUE(Recover(db, 22, rotate).empty());
  ASSERT_TRUE((*log)->Remove().ok());
  EXPECT_FALSE(std::filesystem::exists(names[0]));
  EXPECT_FALSE(std::filesystem::exists(names[1]));
}

// Records that do not continue the revision the map file holds (a gap: the
// older file was emptied) are not returned.
TEST(RedoLogTest, AGapEndsRecovery) {
  const std::string db = NewDb();
  {
    auto log = RedoLog::Open(db, "", 0, 1 << 20, nullptr);
    ASSERT_TRUE(log.ok()) << log.status().ToString();
    AppendRange(**log, 5, 8);
  }
  EXPECT_TRUE(Recover(db, 2).empty());  // the file holds 1..2; 3 and 4 are missing
  ExpectRevisions(Recover(db, 4), 5, 8);
}

}  // namespace
}  // namespace oltsm::storage
