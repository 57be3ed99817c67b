// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Generators for the paper's 8 terrains (its "Terrain description" table), one tile each, the
/// walking direction +x, the robot starting on a flat platform at x in [0, start_platform).
/// Difficulty d in [0, 1] moves every feature linearly across the table's range, so d = 0 gives
/// the range's easy end and d = 1 its hard end:
///
///   terrain      feature (table range)                    formula                  authors' code
///   slope        angle (0-20 deg)                          20 d deg                 tan = 0.4 d (21.8 deg at 1)
///   stairs up    step height (0.05-0.23 m), tread 0.30 m   0.05 + 0.18 d            same
///   stairs down  step height (0.05-0.23 m)                 0.05 + 0.18 d            same
///   discrete     protrusion height (0.1-0.2 m)             0.1 + 0.1 d              0.05 + 0.1 d
///   gap          ditch width (0.1-0.8 m), depth 0.5-1.5 m  0.1 + 0.7 d              same, 4 gaps
///   hurdle       height (0.2-0.4 m), width (0.1-0.3 m)     h in [0.2 d, 0.15 + 0.25 d] (floored at
///                                                          0.2), width 0.1 + 0.2 d  same, 4 hurdles
///   mix1         gaps (0.1-0.8 m) and steps (0.1-0.15 m)   0.1 + 0.7 d, 0.1 + 0.05 d
///   mix2         single-log bridge width (1.0-0.5 m) and   1.0 - 0.5 d, 0.1 + 0.15 d
///                steps on it (0.1-0.25 m)
///
/// Hurdle heights are drawn per hurdle from [max(0.2, 0.2 d), max(0.2, 0.15 + 0.25 d)] so that
/// every hurdle is within the table's range. Surface roughness (the authors': uniform noise of
/// amplitude U(0.01, 0.01 + 0.02 d) m, smoothed over 4 cells) is added unless turned off.
/// `TerrainFeatures` reports what was built, so tests and benchmarks can check it.

#include "cmoe/core/angle.hpp"
#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/terrain/heightfield.hpp"

#include <algorithm>  // clamp, max, min
#include <cmath>      // tan, lround, ceil
#include <string>     // string, to_string
#include <vector>     // vector

namespace cmoe {

enum class TerrainType { Flat, Slope, StairsUp, StairsDown, Discrete, Gap, Hurdle, Mix1, Mix2 };

/// The paper's 8 terrains, in its table's order (flat is extra).
inline constexpr TerrainType kPaperTerrains[] = {
    TerrainType::Slope,  TerrainType::StairsUp, TerrainType::StairsDown, TerrainType::Gap,
    TerrainType::Hurdle, TerrainType::Discrete, TerrainType::Mix1,       TerrainType::Mix2};

inline const char* to_string(TerrainType t) noexcept {
  switch (t) {
    case TerrainType::Flat: return "flat";
    case TerrainType::Slope: return "slope";
    case TerrainType::StairsUp: return "stairs_up";
    case TerrainType::StairsDown: return "stairs_down";
    case TerrainType::Discrete: return "discrete";
    case TerrainType::Gap: return "gap";
    case TerrainType::Hurdle: return "hurdle";
    case TerrainType::Mix1: return "mix1";
    case TerrainType::Mix2: return "mix2";
  }
  return "flat";
}

/// The size and surface of a tile.
struct TerrainTileConfig {
  double length = 10.0;  ///< along x, the walking direction (m)
  double width = 10.0;   ///< along y (m)
  double horizontal_scale = 0.05;
  double start_platform = 2.0;  ///< flat start (m)
  bool roughness = true;
  double roughness_min = 0.01;  ///< amplitude at d = 0 (m)
  double roughness_max = 0.03;  ///< at d = 1
  double stair_tread = 0.30;
  double gap_depth_min = 0.5, gap_depth_max = 1.5;
  double pit_depth = 1.0;  ///< around the mix2 bridge
};

inline Status validate(const TerrainTileConfig& c) {
  auto bad = [](const char* n, const char* r, double v) {
    return make_error(ErrorCode::OutOfRange, n, r, std::to_string(v), "TerrainTileConfig");
  };
  if (!(c.horizontal_scale > 0.0 && c.horizontal_scale <= 1.0)) return bad("horizontal_scale", "in (0, 1]", c.horizontal_scale);
  if (!(c.length >= 4 * c.horizontal_scale && c.length <= 1000)) return bad("length", "in [4 cells, 1000]", c.length);
  if (!(c.width >= 4 * c.horizontal_scale && c.width <= 1000)) return bad("width", "in [4 cells, 1000]", c.width);
  if (!(c.start_platform >= 0 && c.start_platform < c.length)) return bad("start_platform", "in [0, length)", c.start_platform);
  if (!(c.roughness_min >= 0 && c.roughness_max >= c.roughness_min)) return bad("roughness_max", ">= roughness_min >= 0", c.roughness_max);
  if (!(c.stair_tread > 0)) return bad("stair_tread", "> 0", c.stair_tread);
  if (!(c.gap_depth_min > 0 && c.gap_depth_max >= c.gap_depth_min)) return bad("gap_depth_max", ">= gap_depth_min > 0", c.gap_depth_max);
  return {};
}

/// What a tile holds (zero where a feature does not apply).
struct TerrainFeatures {
  TerrainType type = TerrainType::Flat;
  double difficulty = 0;
  double slope_deg = 0;
  double step_height = 0;       ///< stairs; mix1 steps; mix2 steps on the bridge
  double discrete_height = 0;   ///< the largest protrusion
  double gap_width = 0;         ///< gap, mix1
  double hurdle_height_min = 0, hurdle_height_max = 0;  ///< range the hurdles are drawn from
  double hurdle_width = 0;
  double bridge_width = 0;  ///< mix2
  double roughness = 0;     ///< amplitude used (m)
  Index count = 0;          ///< gaps, hurdles or steps to place; 0: the generator's default
  std::vector<double> feature_x;  ///< x where each gap, hurdle, step or bridge section starts
};

/// The features a type has at difficulty d (the file comment's formulas).
inline TerrainFeatures terrain_parameters(TerrainType t, double difficulty) {
  const double d = std::clamp(std::isfinite(difficulty) ? difficulty : 0.0, 0.0, 1.0);
  TerrainFeatures f;
  f.type = t;
  f.difficulty = d;
  switch (t) {
    case TerrainType::Flat: break;
    case TerrainType::Slope: f.slope_deg = 20.0 * d; break;
    case TerrainType::StairsUp:
    case TerrainType::StairsDown: f.step_height = 0.05 + 0.18 * d; break;
    case TerrainType::Discrete: f.discrete_height = 0.1 + 0.1 * d; break;
    case TerrainType::Gap: f.gap_width = 0.1 + 0.7 * d; break;
    case TerrainType::Hurdle:
      f.hurdle_height_min = std::max(0.2, 0.2 * d);
      f.hurdle_height_max = std::max(0.2, 0.15 + 0.25 * d);
      f.hurdle_width = 0.1 + 0.2 * d;
      break;
    case TerrainType::Mix1:
      f.gap_width = 0.1 + 0.7 * d;
      f.step_height = 0.1 + 0.05 * d;
      break;
    case TerrainType::Mix2:
      f.bridge_width = 1.0 - 0.5 * d;
      f.step_height = 0.1 + 0.15 * d;
      break;
  }
  return f;
}

/// A generated tile: its heightfield (origin at the tile's corner) and what it holds.
struct Terrain {
  Heightfield field;
  TerrainFeatures features;
};

namespace detail {
inline Index cells(double metres, double hs) { return static_cast<Index>(std::lround(metres / hs)); }

// sets rows [x0, x1) (metres) to h, or adds h when `add`
inline void fill_x(Heightfield& f, double x0, double x1, float h, bool add = false) {
  const double hs = f.horizontal_scale;
  const Index i0 = std::clamp<Index>(cells(x0, hs), 0, f.nx()), i1 = std::clamp<Index>(cells(x1, hs), 0, f.nx());
  for (Index i = i0; i < i1; ++i) {
    if (add) f.heights.row(i).array() += h;
    else f.heights.row(i).setConstant(h);
  }
}

inline void add_roughness(Heightfield& f, double amplitude, Rng& rng) {
  if (amplitude <= 0) return;
  // uniform noise on a 4x coarser grid, bilinearly upsampled (terrain_utils' downsampled noise)
  const Index k = 4, cx = f.nx() / k + 2, cy = f.ny() / k + 2;
  Matrix<float> coarse(cx, cy);
  for (Index i = 0; i < cx; ++i)
    for (Index j = 0; j < cy; ++j) coarse(i, j) = static_cast<float>(rng.uniform(-amplitude, amplitude));
  for (Index i = 0; i < f.nx(); ++i)
    for (Index j = 0; j < f.ny(); ++j) {
      const double gx = double(i) / k, gy = double(j) / k;
      const Index a = static_cast<Index>(gx), b = static_cast<Index>(gy);
      const double u = gx - a, v = gy - b;
      const double z = (1 - u) * ((1 - v) * coarse(a, b) + v * coarse(a, b + 1)) +
                       u * ((1 - v) * coarse(a + 1, b) + v * coarse(a + 1, b + 1));
      f.heights(i, j) += static_cast<float>(z);
    }
}
}  // namespace detail

/// One tile with the given features (`terrain_parameters` or the caller's own values).
inline Terrain generate_terrain(const TerrainFeatures& features, const TerrainTileConfig& c, Rng& rng) {
  CMOE_ASSERT(validate(c).ok(), "generate_terrain: invalid TerrainTileConfig");
  Terrain out;
  out.features = features;
  TerrainFeatures& f = out.features;
  const TerrainType t = f.type;
  const double hs = c.horizontal_scale;
  out.field = make_heightfield(std::max<Index>(2, detail::cells(c.length, hs)),
                               std::max<Index>(2, detail::cells(c.width, hs)), hs);
  Heightfield& h = out.field;
  const double L = c.length, x0 = c.start_platform;
  switch (t) {
    case TerrainType::Flat: break;
    case TerrainType::Slope: {
      // up, a 1 m top, down; each ramp 40 % of what follows the platform
      const double g = std::tan(f.slope_deg * kPi / 180.0);
      const double ramp = 0.4 * (L - x0 - 1.0);
      for (Index i = 0; i < h.nx(); ++i) {
        const double x = (static_cast<double>(i) + 0.5) * hs;
        double z = 0;
        if (x >= x0 && x < x0 + ramp) z = g * (x - x0);
        else if (x >= x0 + ramp && x < x0 + ramp + 1.0) z = g * ramp;
        else if (x >= x0 + ramp + 1.0 && x < x0 + 2 * ramp + 1.0) z = g * (x0 + 2 * ramp + 1.0 - x);
        h.heights.row(i).setConstant(static_cast<float>(z));
      }
      f.feature_x = {x0, x0 + ramp + 1.0};
      break;
    }
    case TerrainType::StairsUp:
    case TerrainType::StairsDown: {
      const double sign = t == TerrainType::StairsUp ? 1.0 : -1.0;
      const Index fit = std::max<Index>(1, static_cast<Index>((L - x0 - 1.0) / c.stair_tread));
      const Index n = f.count > 0 ? std::min(f.count, fit) : fit;
      for (Index k = 0; k < n; ++k) {
        const double xs = x0 + static_cast<double>(k) * c.stair_tread;
        detail::fill_x(h, xs, L, static_cast<float>(sign * f.step_height), true);
        f.feature_x.push_back(xs);
      }
      break;
    }
    case TerrainType::Discrete: {
      // 20 rectangles of 0.5-1.5 m with heights from {+-h, +-h/2}, past the platform
      for (int r = 0; r < 20; ++r) {
        const double sx = rng.uniform(0.5, 1.5), sy = rng.uniform(0.5, 1.5);
        const double px = rng.uniform(x0, std::max(x0, L - sx)), py = rng.uniform(0.0, std::max(0.0, c.width - sy));
        const double levels[] = {-1.0, -0.5, 0.5, 1.0};
        const double z = f.discrete_height * levels[rng.uniform_int(4)];
        const Index i0 = detail::cells(px, hs), i1 = std::min(h.nx(), detail::cells(px + sx, hs));
        const Index j0 = detail::cells(py, hs), j1 = std::min(h.ny(), detail::cells(py + sy, hs));
        for (Index i = i0; i < i1; ++i)
          for (Index j = j0; j < j1; ++j) h.heights(i, j) = static_cast<float>(z);
        f.feature_x.push_back(px);
      }
      break;
    }
    case TerrainType::Gap: {
      double x = x0;
      const Index n = f.count > 0 ? f.count : 4;
      for (Index g = 0; g < n && x + f.gap_width < L; ++g) {
        const double depth = rng.uniform(c.gap_depth_min, c.gap_depth_max);
        detail::fill_x(h, x, x + f.gap_width, static_cast<float>(-depth));
        f.feature_x.push_back(x);
        x += f.gap_width + rng.uniform(0.8, 1.4);
      }
      break;
    }
    case TerrainType::Hurdle: {
      double x = x0;
      const Index n = f.count > 0 ? f.count : 4;
      for (Index k = 0; k < n && x + f.hurdle_width < L; ++k) {
        const double z = rng.uniform(f.hurdle_height_min, f.hurdle_height_max);
        detail::fill_x(h, x, x + f.hurdle_width, static_cast<float>(z));
        f.feature_x.push_back(x);
        x += f.hurdle_width + rng.uniform(1.2, 2.0);
      }
      break;
    }
    case TerrainType::Mix1: {
      // gap, 1 m landing, step up, 1 m, repeated
      double x = x0;
      float level = 0.0f;
      for (int k = 0; k < 3 && x + f.gap_width + 2.0 < L; ++k) {
        const double depth = rng.uniform(c.gap_depth_min, c.gap_depth_max);
        detail::fill_x(h, x, x + f.gap_width, static_cast<float>(level - depth));
        f.feature_x.push_back(x);
        x += f.gap_width + 1.0;
        level += static_cast<float>(f.step_height);
        detail::fill_x(h, x, L, level);
        f.feature_x.push_back(x);
        x += 1.0;
      }
      break;
    }
    case TerrainType::Mix2: {
      // a bridge of width b along the tile's middle over a pit, rising in steps of h every 1.2 m
      const double yc = c.width / 2, b = f.bridge_width;
      const double xe = L - 1.0;
      for (Index i = detail::cells(x0, hs); i < detail::cells(xe, hs) && i < h.nx(); ++i)
        for (Index j = 0; j < h.ny(); ++j) {
          const double y = (static_cast<double>(j) + 0.5) * hs;
          if (std::abs(y - yc) > b / 2) h.heights(i, j) = static_cast<float>(-c.pit_depth);
        }
      float level = 0.0f;
      for (double x = x0 + 1.2; x + 1.2 < xe; x += 1.2) {
        level += static_cast<float>(f.step_height);
        for (Index i = detail::cells(x, hs); i < h.nx(); ++i)
          for (Index j = 0; j < h.ny(); ++j)
            if (h.heights(i, j) > -c.pit_depth / 2 || i >= detail::cells(xe, hs)) h.heights(i, j) = level;
        f.feature_x.push_back(x);
      }
      break;
    }
  }
  if (c.roughness) {
    f.roughness = rng.uniform(c.roughness_min, c.roughness_min + (c.roughness_max - c.roughness_min) * f.difficulty);
    detail::add_roughness(h, f.roughness, rng);
  }
  return out;
}

/// One tile of type `t` at difficulty d (see the file comment).
inline Terrain generate_terrain(TerrainType t, double difficulty, const TerrainTileConfig& c, Rng& rng) {
  return generate_terrain(terrain_parameters(t, difficulty), c, rng);
}

/// The paper's benchmark runway of a terrain: 3 m wide, 18 m long, the features starting 2 m in.
inline Terrain make_runway(TerrainType t, double difficulty, Rng& rng, double horizontal_scale = 0.05) {
  TerrainTileConfig c;
  c.length = 18.0;
  c.width = 3.0;
  c.horizontal_scale = horizontal_scale;
  return generate_terrain(t, difficulty, c, rng);
}

/// One segment of a course: what it holds and its length.
struct CourseSegment {
  TerrainFeatures features;
  double length = 6.0;
};

/// A course along x (3 m wide by default): each segment a tile with a 1 m platform first, lifted
/// so that it starts at the height where the previous one ended. `segment_x` receives each
/// segment's start.
inline Heightfield make_course(const std::vector<CourseSegment>& segments, Rng& rng,
                               std::vector<double>* segment_x = nullptr, double width = 3.0,
                               double horizontal_scale = 0.05, bool roughness = false) {
  std::vector<Terrain> parts;
  Index nx = 0;
  for (const auto& s : segments) {
    TerrainTileConfig c;
    c.length = s.length;
    c.width = width;
    c.horizontal_scale = horizontal_scale;
    c.start_platform = std::min(1.0, s.length / 4);
    c.roughness = roughness;
    parts.push_back(generate_terrain(s.features, c, rng));
    nx += parts.back().field.nx();
  }
  const Index ny = parts.empty() ? 2 : parts.front().field.ny();
  Heightfield out = make_heightfield(std::max<Index>(2, nx), ny, horizontal_scale);
  Index at = 0;
  float base = 0.0f;
  if (segment_x != nullptr) segment_x->clear();
  for (const auto& p : parts) {
    if (segment_x != nullptr) segment_x->push_back(static_cast<double>(at) * horizontal_scale);
    out.heights.middleRows(at, p.field.nx()) = p.field.heights.array() + base;
    at += p.field.nx();
    // continue from the height of the segment's last row, along its middle
    base = out.heights(at - 1, ny / 2);
  }
  return out;
}

/// The paper's mixed course (its expert-activation figure): three 0.3 m hurdles, a 15 degree
/// uphill, 10 steps down, three 0.6 m gaps.
inline std::vector<CourseSegment> paper_mixed_course() {
  std::vector<CourseSegment> s(4);
  s[0].features = terrain_parameters(TerrainType::Hurdle, 1.0);
  s[0].features.hurdle_height_min = s[0].features.hurdle_height_max = 0.3;
  s[0].features.hurdle_width = 0.2;
  s[0].features.count = 3;
  s[0].length = 7.0;
  s[1].features = terrain_parameters(TerrainType::Slope, 0.75);  // 15 degrees, up and down
  s[1].length = 8.0;
  s[2].features = terrain_parameters(TerrainType::StairsDown, 0.5);
  s[2].features.count = 10;
  s[2].length = 5.0;
  s[3].features = terrain_parameters(TerrainType::Gap, 5.0 / 7.0);  // 0.6 m
  s[3].features.count = 3;
  s[3].length = 7.0;
  return s;
}

}  // namespace cmoe
