// storage/allocator.h against the allocator the server links: this binary
// links jemalloc as oltsm-server does (tests/storage/CMakeLists.txt).
#include "storage/allocator.h"

#include <gtest/gtest.h>

#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <thread>

extern "C" int mallctl(const char* name, void* oldp, std::size_t* oldlenp, void* newp, std::size_t newlen);

namespace oltsm::storage {
namespace {

constexpr std::size_t kBig = 64u << 20;  // an export's size class, past jemalloc's 8 MiB oversize threshold

// Bytes of physical memory the allocator holds (jemalloc "stats.resident",
// refreshed through "epoch").
std::size_t Resident() {
  std::uint64_t epoch = 1;
  std::size_t len = sizeof epoch;
  EXPECT_EQ(mallctl("epoch", &epoch, &len, &epoch, len), 0);
  std::size_t resident = 0;
  len = sizeof resident;
  EXPECT_EQ(mallctl("stats.resident", &resident, &len, nullptr, 0), 0);
  return resident;
}

// Allocates and touches `kBig` bytes, frees them; returns how much more the
// allocator holds afterwards than before.
long RetainedAfterOneBigTask() {
  const std::size_t before = Resident();
  void* big = std::malloc(kBig);
  EXPECT_NE(big, nullptr);
  std::memset(big, 1, kBig);
  asm volatile("" : : "r"(big) : "memory");  // the pages are written: not elided
  std::free(big);
  return static_cast<long>(Resident()) - static_cast<long>(before);
}

TEST(AllocatorTest, AThreadThatKeepsItsPagesReusesThem) {
  long kept = 0, default_kept = 0;
  bool bound = false, again = false;
  // Each on a thread of its own, so the first keeps nothing bound.
  std::thread([&] { default_kept = RetainedAfterOneBigTask(); }).join();
  std::thread([&] {
    bound = KeepFreedPagesOnThisThread();
    again = KeepFreedPagesOnThisThread();
    kept = RetainedAfterOneBigTask();
  }).join();
  ASSERT_TRUE(bound) << "jemalloc is linked: the thread gets an arena of its own";
  EXPECT_TRUE(again);
  // The default gives a big allocation's pages back at once; the bound
  // thread's arena keeps them for the next task.
  EXPECT_LT(default_kept, static_cast<long>(kBig / 4));
  EXPECT_GT(kept, static_cast<long>(kBig * 9 / 10));
}

}  // namespace
}  // namespace oltsm::storage
