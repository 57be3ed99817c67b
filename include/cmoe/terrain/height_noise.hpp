// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The elevation map's noise models (the paper's "Domain Randomization" section and the authors'
/// code), each a function of an explicit `Rng`:
///
///   salt and pepper   the paper's formula: each point independently becomes U(M, M + S) with
///                     probability p, U(m - S, m) with probability p, else stays; M and m are the
///                     map's maximum and minimum and S = M - m, so the ranges are the paper's
///                     U(M, 2M - m) and U(2m - M, m). `SaltPepperMode::FixedCount` is the
///                     authors' code instead: exactly n distinct points up and n down (n = 4).
///                     `local_window` takes M and m over a (2k + 1)^2 window around each point,
///                     and `min_spread` uses S = max(M - m, min_spread), so flat ground can be
///                     disturbed too (with S = 0 the paper's formula leaves it unchanged).
///   uniform           U(-a, a) added to every point (the authors': a = 0.03 m)
///   Gaussian          N(0, sigma^2) added to every point
///   delay             with probability q the map is not refreshed (the authors': q = 0.2), or a
///                     fixed lag of k frames
///   per episode       xy offset N(0, 0.05^2) each, yaw U(-0.2, 0.2) (see elevation_map.hpp)
///   chamfer           right-angled edges of the observed map are rounded: within r of a jump
///                     larger than `chamfer_jump`, each point becomes the mean over a
///                     (2r + 1)^2 window; r is drawn from [chamfer_radius_min, chamfer_radius_max]
///                     (metres, in map cells). Flat and linear regions are unchanged.
///   intensity         p, a and sigma are multiplied by
///                     intensity_at_0 + (intensity_at_1 - intensity_at_0) difficulty
///
/// Maps are rows x cols vectors, x outer (elevation_map.hpp), in metres.

#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"

#include <algorithm>  // max, min, clamp, find
#include <array>      // array
#include <cmath>      // isfinite, lround
#include <cstdint>    // uint64_t
#include <deque>      // deque
#include <utility>    // pair, swap
#include <string>     // to_string
#include <vector>     // vector

namespace cmoe {

enum class SaltPepperMode {
  None,
  Probability,  ///< the paper's formula (probability p per side)
  FixedCount,   ///< the authors' code: n points up and n down
};

struct HeightNoiseConfig {
  SaltPepperMode salt_pepper = SaltPepperMode::Probability;
  double salt_pepper_probability = 0.02;  ///< p per side
  Index salt_pepper_count = 4;            ///< n per side (FixedCount)
  Index local_window = 0;                 ///< k: M, m over (2k+1)^2 around a point; 0 = whole map
  double min_spread = 0.0;                ///< S >= min_spread (m)
  double uniform = 0.03;                  ///< a (m)
  double gaussian = 0.0;                  ///< sigma (m)
  double delay_probability = 0.2;         ///< q
  Index delay_frames = 0;                 ///< k > 0: a fixed lag instead of random refresh
  double offset_std = 0.05;               ///< per-episode xy offset (m)
  double yaw_range = 0.2;                 ///< per-episode yaw noise U(-r, r) (rad)
  double chamfer_radius_min = 0.0;        ///< (m); 0 and 0: no chamfer
  double chamfer_radius_max = 0.0;
  double chamfer_jump = 0.05;  ///< a jump larger than this is an edge (m)
  double intensity_at_0 = 1.0;  ///< noise intensity at difficulty 0
  double intensity_at_1 = 1.0;  ///< and at difficulty 1

  /// The multiplier of p, a and sigma at a difficulty in [0, 1].
  double intensity(double difficulty) const noexcept {
    const double d = std::isfinite(difficulty) ? std::clamp(difficulty, 0.0, 1.0) : 0.0;
    return intensity_at_0 + (intensity_at_1 - intensity_at_0) * d;
  }
};

/// The authors' noise (humanoid.py): fixed-count salt and pepper, U(+-0.03 m), 20 % delay,
/// offset N(0, 0.05), yaw U(+-0.2), no chamfer.
inline HeightNoiseConfig authors_height_noise() {
  HeightNoiseConfig c;
  c.salt_pepper = SaltPepperMode::FixedCount;
  return c;
}

inline Status validate(const HeightNoiseConfig& c) {
  auto bad = [](const char* n, const char* range, double v) {
    return make_error(ErrorCode::OutOfRange, n, range, std::to_string(v), "HeightNoiseConfig");
  };
  if (!(c.salt_pepper_probability >= 0.0 && c.salt_pepper_probability <= 0.5))
    return bad("salt_pepper_probability", "in [0, 0.5]", c.salt_pepper_probability);
  if (c.salt_pepper_count < 0) return bad("salt_pepper_count", ">= 0", double(c.salt_pepper_count));
  if (c.local_window < 0) return bad("local_window", ">= 0", double(c.local_window));
  for (auto [n, v] : {std::pair<const char*, double>{"min_spread", c.min_spread}, {"uniform", c.uniform},
                      {"gaussian", c.gaussian}, {"offset_std", c.offset_std}, {"yaw_range", c.yaw_range},
                      {"chamfer_radius_min", c.chamfer_radius_min}, {"chamfer_jump", c.chamfer_jump},
                      {"intensity_at_0", c.intensity_at_0}, {"intensity_at_1", c.intensity_at_1}})
    if (!(std::isfinite(v) && v >= 0.0)) return bad(n, ">= 0", v);
  if (!(c.delay_probability >= 0.0 && c.delay_probability <= 1.0))
    return bad("delay_probability", "in [0, 1]", c.delay_probability);
  if (c.delay_frames < 0 || c.delay_frames > 1000) return bad("delay_frames", "in [0, 1000]", double(c.delay_frames));
  if (!(std::isfinite(c.chamfer_radius_max) && c.chamfer_radius_max >= c.chamfer_radius_min))
    return bad("chamfer_radius_max", ">= chamfer_radius_min", c.chamfer_radius_max);
  if (c.intensity(0.0) * c.salt_pepper_probability > 0.5 || c.intensity(1.0) * c.salt_pepper_probability > 0.5)
    return bad("salt_pepper_probability x intensity", "<= 0.5", c.salt_pepper_probability);
  return {};
}

/// The per-episode map noise.
struct EpisodeMapNoise {
  double offset_x = 0, offset_y = 0, yaw = 0;
};

inline EpisodeMapNoise draw_episode_map_noise(const HeightNoiseConfig& c, Rng& rng) noexcept {
  EpisodeMapNoise n;
  n.offset_x = rng.normal(0.0, c.offset_std);
  n.offset_y = rng.normal(0.0, c.offset_std);
  n.yaw = rng.uniform(-c.yaw_range, c.yaw_range);
  return n;
}

namespace detail {
// max and min of map (rows x cols) over the (2k + 1)^2 window around (i, j), k >= 1
inline void window_extrema(const Vector<float>& m, Index rows, Index cols, Index i, Index j,
                           Index k, float& hi, float& lo) noexcept {
  const Index i0 = std::max<Index>(0, i - k), i1 = std::min(rows - 1, i + k);
  const Index j0 = std::max<Index>(0, j - k), j1 = std::min(cols - 1, j + k);
  hi = m(i0 * cols + j0);
  lo = hi;
  for (Index a = i0; a <= i1; ++a)
    for (Index b = j0; b <= j1; ++b) {
      hi = std::max(hi, m(a * cols + b));
      lo = std::min(lo, m(a * cols + b));
    }
}
}  // namespace detail

/// Salt-and-pepper noise on a map (rows x cols, x outer) in place; returns the number of points
/// replaced. M and m are taken from the map before any replacement.
inline Index apply_salt_pepper(VectorRef<float> map, Index rows, Index cols, const HeightNoiseConfig& c,
                               double difficulty, Rng& rng) {
  CMOE_ASSERT(map.size() == rows * cols, "apply_salt_pepper: map size");
  if (c.salt_pepper == SaltPepperMode::None || map.size() == 0) return 0;
  // the local windows read the map before any replacement: a copy, only when there are windows
  const Vector<float> clean = c.local_window > 0 ? Vector<float>(map) : Vector<float>();
  const float map_hi = map.maxCoeff(), map_lo = map.minCoeff();
  auto replace = [&](Index idx, bool up) {
    float hi = map_hi, lo = map_lo;
    if (c.local_window > 0)
      detail::window_extrema(clean, rows, cols, idx / cols, idx % cols, c.local_window, hi, lo);
    const double spread = std::max(static_cast<double>(hi) - lo, c.min_spread);
    map(idx) = static_cast<float>(up ? rng.uniform(hi, hi + spread) : rng.uniform(lo - spread, lo));
  };
  Index n = 0;
  if (c.salt_pepper == SaltPepperMode::Probability) {
    const double p = c.salt_pepper_probability * c.intensity(difficulty);
    for (Index i = 0; i < map.size(); ++i) {
      const double u = rng.uniform();
      if (u < p) {
        replace(i, true);
        ++n;
      } else if (u < 2.0 * p) {
        replace(i, false);
        ++n;
      }
    }
    return n;
  }
  // FixedCount: 2n distinct points, the first n up, each subset equally likely. A few points:
  // drawn and redrawn while they repeat one already taken (no allocation); many: a partial
  // Fisher-Yates shuffle of all indices.
  const Index count = std::min<Index>(2 * c.salt_pepper_count, map.size());
  constexpr Index few = 32;
  if (count <= few && 4 * count <= map.size()) {
    std::array<Index, few> taken{};
    for (Index i = 0; i < count; ++i) {
      Index j = 0;
      bool repeat = true;
      while (repeat) {
        j = static_cast<Index>(rng.uniform_int(static_cast<std::uint64_t>(map.size())));
        repeat = std::find(taken.begin(), taken.begin() + i, j) != taken.begin() + i;
      }
      taken[static_cast<std::size_t>(i)] = j;
      replace(j, i < c.salt_pepper_count);
      ++n;
    }
    return n;
  }
  std::vector<Index> idx(static_cast<std::size_t>(map.size()));
  for (Index i = 0; i < map.size(); ++i) idx[static_cast<std::size_t>(i)] = i;
  for (Index i = 0; i < count; ++i) {  // partial Fisher-Yates
    const Index j = i + static_cast<Index>(rng.uniform_int(static_cast<std::uint64_t>(map.size() - i)));
    std::swap(idx[static_cast<std::size_t>(i)], idx[static_cast<std::size_t>(j)]);
    replace(idx[static_cast<std::size_t>(i)], i < c.salt_pepper_count);
    ++n;
  }
  return n;
}

/// U(-a, a) and N(0, sigma^2) noise, both scaled by the intensity at `difficulty`.
inline void apply_additive_noise(VectorRef<float> map, const HeightNoiseConfig& c, double difficulty,
                                 Rng& rng) noexcept {
  const double s = c.intensity(difficulty), a = c.uniform * s, g = c.gaussian * s;
  for (Index i = 0; i < map.size(); ++i) {
    double v = map(i);
    if (a > 0.0) v += rng.uniform(-a, a);
    if (g > 0.0) v += g * rng.normal();
    map(i) = static_cast<float>(v);
  }
}

/// Rounds right-angled edges: points within `radius` cells of a jump larger than `jump` become
/// the mean of their (2 radius + 1)^2 window (clipped at the map's border). Returns the number of
/// points changed.
inline Index chamfer_edges(VectorRef<float> map, Index rows, Index cols, Index radius, double jump) {
  CMOE_ASSERT(map.size() == rows * cols, "chamfer_edges: map size");
  if (radius <= 0) return 0;
  const Vector<float> m = map;
  std::vector<char> edge(static_cast<std::size_t>(rows * cols), 0);
  for (Index i = 0; i < rows; ++i)
    for (Index j = 0; j < cols; ++j) {
      const float v = m(i * cols + j);
      const bool e = (i + 1 < rows && std::abs(m((i + 1) * cols + j) - v) > jump) ||
                     (j + 1 < cols && std::abs(m(i * cols + j + 1) - v) > jump);
      if (!e) continue;
      // mark the band around the face
      for (Index a = std::max<Index>(0, i - radius); a <= std::min(rows - 1, i + 1 + radius); ++a)
        for (Index b = std::max<Index>(0, j - radius); b <= std::min(cols - 1, j + 1 + radius); ++b)
          edge[static_cast<std::size_t>(a * cols + b)] = 1;
    }
  Index changed = 0;
  for (Index i = 0; i < rows; ++i)
    for (Index j = 0; j < cols; ++j) {
      if (!edge[static_cast<std::size_t>(i * cols + j)]) continue;
      double sum = 0;
      Index n = 0;
      for (Index a = std::max<Index>(0, i - radius); a <= std::min(rows - 1, i + radius); ++a)
        for (Index b = std::max<Index>(0, j - radius); b <= std::min(cols - 1, j + radius); ++b) {
          sum += m(a * cols + b);
          ++n;
        }
      const float v = static_cast<float>(sum / static_cast<double>(n));
      if (v != m(i * cols + j)) ++changed;
      map(i * cols + j) = v;
    }
  return changed;
}

/// A chamfer radius in map cells drawn from the config's range (0 when the range is 0).
inline Index draw_chamfer_radius(const HeightNoiseConfig& c, double cell, Rng& rng) noexcept {
  if (c.chamfer_radius_max <= 0.0 || !(cell > 0.0)) return 0;
  const double r = rng.uniform(c.chamfer_radius_min, c.chamfer_radius_max);
  return static_cast<Index>(std::lround(r / cell));
}

/// The delay model of one environment: `observe` returns the map the policy sees, which is the
/// fresh one, or (with probability q, or with a fixed lag of k frames) an older one.
class MapDelay {
 public:
  MapDelay() = default;
  explicit MapDelay(const HeightNoiseConfig& c) : q_(c.delay_probability), k_(c.delay_frames) {}

  /// Starts an episode: the first map is always fresh.
  void reset() { history_.clear(); }

  /// The map to observe for this step's `fresh` map.
  Vector<float> observe(const Vector<float>& fresh, Rng& rng) {
    if (k_ > 0) {
      history_.push_back(fresh);
      while (static_cast<Index>(history_.size()) > k_ + 1) history_.pop_front();
      return history_.front();
    }
    if (history_.empty() || !(rng.uniform() < q_)) {
      history_.assign(1, fresh);
    }
    return history_.front();
  }

 private:
  double q_ = 0.2;
  Index k_ = 0;
  std::deque<Vector<float>> history_;
};

}  // namespace cmoe
