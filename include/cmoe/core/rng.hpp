// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// A seeded, allocation-free random number generator with no global state.
///
/// The generator is xoshiro256** (Blackman and Vigna), seeded through splitmix64. Normal draws
/// use the Box-Muller transform. Same seed, same sequence, bit for bit, on one machine (the
/// transcendental functions come from the platform's libm). Every stochastic function in the
/// library takes an `Rng&`.

#include "cmoe/core/config.hpp"

#include <array>        // array    // array
#include <cmath>        // log, sqrt, cos, sin
#include <cstdint>      // uint64_t
#include <type_traits>  // decay_t
#include <utility>      // swap

namespace cmoe {

class Rng {
 public:
  /// The full generator state, for checkpoints.
  struct State {
    std::array<std::uint64_t, 4> s{};  ///< xoshiro256** state words
    double spare = 0.0;                ///< cached second Box-Muller value
    bool has_spare = false;
  };

  /// Seeds the four state words from `seed` with splitmix64 (any seed, including 0, is valid).
  explicit Rng(std::uint64_t seed = 0) noexcept { reseed(seed); }

  void reseed(std::uint64_t seed) noexcept {
    std::uint64_t x = seed;
    for (auto& w : state_.s) w = splitmix64(x);
    state_.has_spare = false;
    state_.spare = 0.0;
  }

  /// Next raw 64-bit output.
  std::uint64_t next_u64() noexcept {
    auto& s = state_.s;
    const std::uint64_t result = rotl(s[1] * 5, 7) * 9;
    const std::uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
  }

  /// Uniform double in [0, 1) with 53 random bits.
  double uniform() noexcept { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }
  /// Uniform double in [lo, hi).
  double uniform(double lo, double hi) noexcept { return lo + (hi - lo) * uniform(); }
  /// Uniform float in [0, 1) with 24 random bits (exactly representable, never 1).
  float uniform_float() noexcept { return static_cast<float>(next_u64() >> 40) * 0x1.0p-24f; }

  /// Uniform integer in [0, n) without modulo bias (draws below 2^64 mod n are rejected);
  /// `n == 0` returns 0.
  std::uint64_t uniform_int(std::uint64_t n) noexcept {
    if (n == 0) return 0;
    const std::uint64_t limit = (0 - n) % n;  // 2^64 mod n
    std::uint64_t x = next_u64();
    while (x < limit) x = next_u64();
    return x % n;
  }

  /// Standard normal draw (Box-Muller; the second value of each pair is cached).
  double normal() noexcept {
    if (state_.has_spare) {
      state_.has_spare = false;
      return state_.spare;
    }
    // u1 in (0, 1] so that log(u1) is finite.
    const double u1 = 1.0 - uniform();
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double theta = 6.283185307179586476925286766559 * u2;
    state_.spare = r * std::sin(theta);
    state_.has_spare = true;
    return r * std::cos(theta);
  }
  /// Normal draw with the given mean and standard deviation.
  double normal(double mean, double stddev) noexcept { return mean + stddev * normal(); }

  /// True with probability `p`.
  bool bernoulli(double p) noexcept { return uniform() < p; }

  /// A new generator seeded from this one's next output (this one advances by one draw).
  Rng split() noexcept { return Rng(next_u64()); }

  /// Advances the state by 2^128 outputs: calling it k times on copies of one generator gives
  /// k non-overlapping streams.
  void jump() noexcept {
    static constexpr std::uint64_t kJump[] = {0x180ec6d33cfd0abaULL, 0xd5a61266f0c9392cULL,
                                              0xa9582618e03fc9aaULL, 0x39abdc4529b1661cULL};
    std::array<std::uint64_t, 4> acc{};
    for (std::uint64_t word : kJump) {
      for (int b = 0; b < 64; ++b) {
        if (word & (std::uint64_t{1} << b)) {
          for (int i = 0; i < 4; ++i) acc[i] ^= state_.s[i];
        }
        next_u64();
      }
    }
    state_.s = acc;
    state_.has_spare = false;
  }

  const State& state() const noexcept { return state_; }
  void set_state(const State& st) noexcept { state_ = st; }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
  static std::uint64_t splitmix64(std::uint64_t& x) noexcept {
    std::uint64_t z = (x += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }

  State state_;
};

/// Fills every coefficient of `m` (a matrix, vector or block) with U[lo, hi), column by column.
template <class M>
void fill_uniform(Rng& rng, M&& m, double lo, double hi) noexcept {
  using Scalar = typename std::decay_t<M>::Scalar;
  for (decltype(m.cols()) j = 0; j < m.cols(); ++j)
    for (decltype(m.rows()) i = 0; i < m.rows(); ++i)
      m(i, j) = static_cast<Scalar>(rng.uniform(lo, hi));
}

/// Fills every coefficient of `m` with N(mean, stddev^2), column by column.
template <class M>
void fill_normal(Rng& rng, M&& m, double mean = 0.0, double stddev = 1.0) noexcept {
  using Scalar = typename std::decay_t<M>::Scalar;
  for (decltype(m.cols()) j = 0; j < m.cols(); ++j)
    for (decltype(m.rows()) i = 0; i < m.rows(); ++i)
      m(i, j) = static_cast<Scalar>(rng.normal(mean, stddev));
}

/// Writes a uniformly random permutation of 0..n-1 into `perm` (Fisher-Yates; size is kept).
template <class Container>
void random_permutation(Rng& rng, Container& perm) noexcept {
  const auto n = static_cast<std::uint64_t>(perm.size());
  for (std::uint64_t i = 0; i < n; ++i) perm[i] = static_cast<typename Container::value_type>(i);
  for (std::uint64_t i = n; i > 1; --i) {
    const std::uint64_t j = rng.uniform_int(i);
    using std::swap;
    swap(perm[i - 1], perm[j]);
  }
}

}  // namespace cmoe
