#pragma once
// ChunkedVector<T>: a vector whose copies share fixed-size chunks and copy a
// chunk only when it is written (copy-on-write). Copying costs O(size/kChunk)
// pointer copies; a write after a copy costs one chunk. This is what lets the
// map's writer publish an immutable snapshot in O(changes) (DESIGN §4).
//
// Not thread-safe for concurrent writes. A copy handed to readers as
// `shared_ptr<const ...>` may be read concurrently with writes to the
// original: the writer never mutates a chunk whose use_count() > 1, and a
// reader never gains a new reference to a chunk it did not already share.

#include <array>
#include <cassert>
#include <cstddef>
#include <memory>
#include <vector>

namespace oltsm::core {

template <typename T, std::size_t kChunk = 64>
class ChunkedVector {
 public:
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }

  const T& operator[](std::size_t i) const {
    assert(i < size_);
    return (*chunks_[i / kChunk])[i % kChunk];
  }
  // Returns a writable reference, un-sharing the chunk first.
  T& Mutable(std::size_t i) {
    assert(i < size_);
    auto& chunk = chunks_[i / kChunk];
    if (chunk.use_count() > 1) chunk = std::make_shared<Chunk>(*chunk);
    return (*chunk)[i % kChunk];
  }
  void push_back(T value) {
    if (size_ % kChunk == 0) chunks_.push_back(std::make_shared<Chunk>());
    const std::size_t i = size_++;
    Mutable(i) = std::move(value);
  }
  // Bytes held by chunks this copy references (shared chunks counted fully).
  std::size_t ApproxBytes() const { return chunks_.size() * (sizeof(Chunk) + 16) + sizeof(*this); }

 private:
  using Chunk = std::array<T, kChunk>;
  std::vector<std::shared_ptr<Chunk>> chunks_;
  std::size_t size_ = 0;
};

}  // namespace oltsm::core
