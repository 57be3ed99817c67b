// SPDX-License-Identifier: BSD-3-Clause
#pragma once

// Deterministic weights addressed by tensor name and element index, the same rule as
// tools/python/hashed.py (see there), so that fixtures of official-size networks need to store
// only inputs and outputs.

#include "cmoe/nn/parameters.hpp"

#include <cmath>
#include <cstdint>
#include <string>

namespace cmoe::test {

inline std::uint64_t fnv1a64(const std::string& s) {
  std::uint64_t h = 0xCBF29CE484222325ULL;
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001B3ULL;
  }
  return h;
}

inline double hashed_uniform(std::uint64_t key, std::uint64_t k) {
  std::uint64_t z = key + (k + 1) * 0x9E3779B97F4A7C15ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  z = z ^ (z >> 31);
  return static_cast<double>(z >> 11) * 0x1.0p-53;
}

/// Fills every tensor of `model` by the hashed rule.
template <class M>
void fill_hashed(M& model) {
  using S = typename M::Scalar;
  for (auto& t : tensors(model)) {
    const std::uint64_t key = fnv1a64(t.name);
    const bool is_std = t.name.size() >= 3 && t.name.compare(t.name.size() - 3, 3, "std") == 0;
    for (Index i = 0; i < t.rows; ++i) {
      for (Index j = 0; j < t.cols; ++j) {
        const auto k = static_cast<std::uint64_t>(i * t.cols + j);  // row-major flat index
        const double u = hashed_uniform(key, k);
        double v;
        if (is_std) {
          v = 0.4 + 0.8 * u;
        } else if (t.rank == 2) {
          v = (2.0 * u - 1.0) / std::sqrt(static_cast<double>(t.cols));
        } else {
          v = 0.2 * (2.0 * u - 1.0);
        }
        t.data[j * t.rows + i] = static_cast<S>(static_cast<float>(v));
      }
    }
  }
}

}  // namespace cmoe::test
