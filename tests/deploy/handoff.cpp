// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/deploy/handoff.hpp"

#include <doctest/doctest.h>

#include <atomic>
#include <cstdint>
#include <thread>

using namespace cmoe;

namespace {
struct Sample {  // a value whose parts must come from the same publish
  std::uint64_t seq = 0;
  double a = 0, b = 0;
  std::uint64_t check = 0;
};
Sample sample_of(std::uint64_t s) { return Sample{s, 0.5 * static_cast<double>(s), -static_cast<double>(s), s * 2654435761u}; }
}  // namespace

TEST_CASE("the hand-off gives the newest value once, nothing before the first publish") {
  LatestValue<Sample> h;
  Sample out;
  CHECK_FALSE(h.take(out));
  h.publish(sample_of(1));
  REQUIRE(h.take(out));
  CHECK(out.seq == 1);
  CHECK_FALSE(h.take(out));  // nothing new
  for (std::uint64_t s = 2; s <= 7; ++s) h.publish(sample_of(s));
  REQUIRE(h.take(out));
  CHECK(out.seq == 7);  // the newest; the ones between are skipped
  CHECK(h.published() == 7);
}

TEST_CASE("across threads the reader sees whole values, newer each time, and the last one") {
  LatestValue<Sample> h;
  constexpr std::uint64_t n = 200000;
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::uint64_t s = 1; s <= n; ++s) h.publish(sample_of(s));
    done.store(true, std::memory_order_release);
  });
  std::uint64_t last = 0, taken = 0, torn = 0, backwards = 0;
  Sample out;
  for (;;) {
    const bool finished = done.load(std::memory_order_acquire);
    if (h.take(out)) {
      ++taken;
      const Sample want = sample_of(out.seq);
      if (out.a != want.a || out.b != want.b || out.check != want.check) ++torn;
      if (out.seq <= last) ++backwards;
      last = out.seq;
    } else if (finished) {
      break;
    }
  }
  writer.join();
  CHECK(torn == 0);
  CHECK(backwards == 0);
  CHECK(last == n);  // the final value arrives
  CHECK(taken >= 1);
}
