// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// A wait-free hand-off of the latest value from one thread to another (a triple buffer): the
/// writer never waits for the reader and the reader never waits for the writer, neither locks,
/// and the reader always gets a whole value, the newest one published (values in between may be
/// skipped, which is what a control loop wants). One writer thread and one reader thread; `T`
/// is copied in and out (keep it a fixed-size struct: no allocation on either side).
///
/// How: three slots. The writer fills its own slot, then swaps it with the shared "middle"
/// slot, marking it fresh; the reader, when the middle is fresh, swaps its own slot with it.
/// Every swap is one atomic exchange on a byte that holds the middle slot's index and the
/// fresh bit.

#include <array>    // array
#include <atomic>   // atomic
#include <cstdint>  // uint8_t, uint64_t

namespace cmoe {

template <class T>
class LatestValue {
 public:
  /// Publishes `v` (writer thread only).
  void publish(const T& v) noexcept {
    slots_[write_] = v;
    const std::uint8_t old = middle_.exchange(static_cast<std::uint8_t>(write_ | kFresh), std::memory_order_acq_rel);
    write_ = old & kIndex;
    published_.fetch_add(1, std::memory_order_relaxed);
  }
  /// Copies the newest published value into `out` and returns true, or returns false when
  /// nothing new was published since the last call (reader thread only).
  bool take(T& out) noexcept {
    if ((middle_.load(std::memory_order_acquire) & kFresh) == 0) return false;
    const std::uint8_t old = middle_.exchange(static_cast<std::uint8_t>(read_), std::memory_order_acq_rel);
    read_ = old & kIndex;
    out = slots_[read_];
    return true;
  }
  /// Values published so far (any thread).
  std::uint64_t published() const noexcept { return published_.load(std::memory_order_relaxed); }

 private:
  static constexpr std::uint8_t kIndex = 3, kFresh = 4;
  std::array<T, 3> slots_{};
  std::uint8_t write_ = 0, read_ = 1;
  std::atomic<std::uint8_t> middle_{2};
  std::atomic<std::uint64_t> published_{0};
};

}  // namespace cmoe
