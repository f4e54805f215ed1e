#pragma once
// ChunkedVector<T>: a vector whose copies share fixed-size chunks and copy a
// chunk only when it is written (copy-on-write). This is what lets the map's
// writer publish an immutable snapshot per batch in O(changes) (DESIGN §4).
//
// Two levels, both shared and both copied on write: pages of kPage chunk
// pointers, chunks of kChunk values. A copy costs O(size / (kChunk · kPage))
// pointer copies (one page pointer per 4096 values at the defaults: a 100k-
// node map's snapshot copies ~25 pointers, not the 1,600 of one level); the
// first write to a chunk after a copy costs that chunk and, the first time
// for its page, the page's kPage pointers.
//
// Not thread-safe for concurrent writes. A copy handed to readers as
// `shared_ptr<const ...>` may be read concurrently with writes to the
// original: the writer never mutates a page or a chunk whose use_count() > 1,
// and a reader never gains a new reference to a page or chunk it did not
// already share.

#include <array>
#include <cassert>
#include <cstddef>
#include <memory>
#include <vector>

namespace oltsm::core {

template <typename T, std::size_t kChunk = 64, std::size_t kPage = 64>
class ChunkedVector {
 public:
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }

  const T& operator[](std::size_t i) const {
    assert(i < size_);
    return (*(*pages_[i / kPerPage])[(i / kChunk) % kPage])[i % kChunk];
  }
  // Returns a writable reference, un-sharing its page and chunk first.
  T& Mutable(std::size_t i) {
    assert(i < size_);
    std::shared_ptr<Chunk>& chunk = MutablePage(i / kPerPage)[(i / kChunk) % kPage];
    if (chunk.use_count() > 1) chunk = std::make_shared<Chunk>(*chunk);
    return (*chunk)[i % kChunk];
  }
  void push_back(T value) {
    const std::size_t i = size_;
    if (i % kPerPage == 0) pages_.push_back(std::make_shared<Page>());
    if (i % kChunk == 0) MutablePage(i / kPerPage)[(i / kChunk) % kPage] = std::make_shared<Chunk>();
    ++size_;
    Mutable(i) = std::move(value);
  }
  // Bytes held by the pages and chunks this copy references (shared ones
  // counted fully).
  std::size_t ApproxBytes() const {
    const std::size_t chunks = (size_ + kChunk - 1) / kChunk;
    return pages_.size() * (sizeof(Page) + 16) + chunks * (sizeof(Chunk) + 16) + sizeof(*this);
  }

 private:
  using Chunk = std::array<T, kChunk>;
  using Page = std::array<std::shared_ptr<Chunk>, kPage>;
  static constexpr std::size_t kPerPage = kChunk * kPage;

  Page& MutablePage(std::size_t p) {
    std::shared_ptr<Page>& page = pages_[p];
    if (page.use_count() > 1) page = std::make_shared<Page>(*page);
    return *page;
  }

  std::vector<std::shared_ptr<Page>> pages_;
  std::size_t size_ = 0;
};

}  // namespace oltsm::core
