// SPDX-License-Identifier: BSD-3-Clause
#pragma once

// The machine's ceilings, measured by the benchmark itself on the calling thread: the fp32 FMA
// peak (12 independent chains of 16-float fused multiply-adds, as many as Eigen's packets
// allow), the read bandwidth at a working set (a vectorised sum over a buffer of that size,
// repeated until a minimum time), and the cost of streaming a buffer larger than the last
// level cache (what a "cold cache" call sees before it runs).

#include "common/timing.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cstddef>
#include <vector>

namespace cmoe::bench {

/// fp32 GFLOP/s of fused multiply-adds (2 FLOP each), best of `repeats` runs.
inline double fma_peak_gflops(int repeats = 5) {
  using P = Eigen::Array<float, 16, 1>;
  double best = 0;
  volatile float sink = 0;
  for (int r = 0; r < repeats; ++r) {
    P acc[12];
    for (int k = 0; k < 12; ++k) acc[k] = P::Constant(0.001f * static_cast<float>(k + 1));
    const P a = P::Constant(0.999999f), b = P::Constant(1e-7f);
    const long iters = 2000000;
    const auto t0 = now_ns();
    for (long i = 0; i < iters; ++i) {
      for (int k = 0; k < 12; ++k) acc[k] = acc[k] * a + b;
    }
    const double s = static_cast<double>(now_ns() - t0) * 1e-9;
    float total = 0;
    for (int k = 0; k < 12; ++k) total += acc[k].sum();
    sink = sink + total;
    best = std::max(best, 2.0 * 16 * 12 * static_cast<double>(iters) / s * 1e-9);
  }
  return best;
}

/// Read bandwidth (GB/s) over a working set of `bytes`, best of `repeats` timed runs of at
/// least ~20 ms each.
inline double read_bandwidth_gbs(std::size_t bytes, int repeats = 5) {
  const std::size_t n = std::max<std::size_t>(bytes / sizeof(float), 64) / 64 * 64;
  std::vector<float> buf(n, 1.0f);
  Eigen::Map<const Eigen::ArrayXf> v(buf.data(), static_cast<Eigen::Index>(n));
  volatile float sink = 0;
  for (int w = 0; w < 3; ++w) sink = sink + v.sum();  // warm: the set is resident
  const std::size_t passes = std::max<std::size_t>(1, (std::size_t(1) << 30) / (n * sizeof(float)) / 4);
  double best = 0;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = now_ns();
    for (std::size_t p = 0; p < passes; ++p) sink = sink + v.sum();
    const double s = static_cast<double>(now_ns() - t0) * 1e-9;
    best = std::max(best, static_cast<double>(passes * n * sizeof(float)) / s * 1e-9);
  }
  return best;
}

/// Evicts the caches: reads and writes a buffer of `bytes` (64 MiB by default, well past this
/// class of machine's last level cache). Used untimed before each "cold" call.
class CacheFlusher {
 public:
  explicit CacheFlusher(std::size_t bytes = std::size_t(64) << 20) : buf_(bytes / sizeof(float), 1.0f) {}
  void flush() {
    float s = 0;
    for (std::size_t i = 0; i < buf_.size(); i += 16) {
      s += buf_[i];
      buf_[i] = s * 1e-30f;
    }
    sink_ = sink_ + s;
  }

 private:
  std::vector<float> buf_;
  volatile float sink_ = 0;
};

}  // namespace cmoe::bench
