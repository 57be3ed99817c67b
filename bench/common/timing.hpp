// SPDX-License-Identifier: BSD-3-Clause
#pragma once

// Timing helpers shared by the benchmarks and the demo: a monotonic clock, latency summaries
// (median, p99, p99.9, max), CPU pinning and a description of the machine and build.

#include <cmoe/core/types.hpp>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#if defined(__linux__)
#include <sched.h>
#endif

namespace cmoe::bench {

inline std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

struct LatencyStats {
  double median_us = 0, p99_us = 0, p999_us = 0, max_us = 0, mean_us = 0, min_us = 0;
  std::size_t samples = 0;
};

/// Summary of per-call durations in nanoseconds (the vector is sorted in place).
inline LatencyStats summarize(std::vector<double>& ns) {
  LatencyStats s;
  if (ns.empty()) return s;
  std::sort(ns.begin(), ns.end());
  auto q = [&](double p) {
    const auto i = static_cast<std::size_t>(p * static_cast<double>(ns.size() - 1) + 0.5);
    return ns[std::min(i, ns.size() - 1)] / 1000.0;
  };
  s.samples = ns.size();
  s.median_us = q(0.5);
  s.p99_us = q(0.99);
  s.p999_us = q(0.999);
  s.max_us = ns.back() / 1000.0;
  s.min_us = ns.front() / 1000.0;
  double sum = 0;
  for (double v : ns) sum += v;
  s.mean_us = sum / static_cast<double>(ns.size()) / 1000.0;
  return s;
}

/// Pins the calling thread to one CPU; false where unsupported or refused.
inline bool pin_to_cpu(int cpu) {
#if defined(__linux__)
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  return sched_setaffinity(0, sizeof(set), &set) == 0;
#else
  (void)cpu;
  return false;
#endif
}

/// The CPU model name from /proc/cpuinfo ("unknown" elsewhere).
inline std::string cpu_name() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) == 0) {
      const auto colon = line.find(':');
      if (colon != std::string::npos) return line.substr(colon + 2);
    }
  }
  return "unknown";
}

inline std::string compiler_name() {
#if defined(__clang__)
  return "clang " + std::string(__clang_version__);
#elif defined(__GNUC__)
  return "g++ " + std::string(__VERSION__);
#else
  return "unknown compiler";
#endif
}

inline std::string simd_in_use() {
  return Eigen::SimdInstructionSetsInUse();
}

}  // namespace cmoe::bench
