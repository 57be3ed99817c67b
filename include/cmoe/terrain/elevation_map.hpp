// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The robot-centric elevation map: rows x cols points (11 x 7 by default) at
/// x = x_min + ix dx, y = y_min + iy dy in the robot's frame (x -0.1 ... 0.9, y -0.3 ... 0.3,
/// 0.1 m), flattened x outer (index ix cols + iy), as the authors' meshgrid 'ij'.
///
/// A point's world position is base_xy + R(yaw_used) p + offset, where yaw_used is the robot's
/// yaw plus the map's yaw noise (`YawAlignment::RobotYawPlusNoise`), or the yaw noise alone
/// (`YawAlignment::NoiseOnly`, what the authors' code does: their scan points are rotated by a
/// quaternion that holds only the noise), and offset the per-episode xy offset noise. The value is
/// the terrain height there (`HeightFrame::Absolute`, the authors' code) or legged_gym's relative
/// form clip(base_z - base_offset - h, -relative_clip, relative_clip)
/// (`HeightFrame::RelativeToBase`); the observation then scales it (x 5).

#include "cmoe/core/config.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/terrain/heightfield.hpp"

#include <algorithm>  // clamp
#include <cmath>      // cos, sin, isfinite
#include <string>     // to_string

namespace cmoe {

enum class HeightFrame {
  Absolute,        ///< world z of the terrain (the authors' code)
  RelativeToBase,  ///< clip(base_z - base_offset - h) (legged_gym)
};

enum class YawAlignment {
  NoiseOnly,          ///< the points turn by the yaw noise only (the authors' code)
  RobotYawPlusNoise,  ///< the points turn with the robot (robot yaw + noise)
};

struct ElevationMapConfig {
  Index rows = 11;  ///< along x (outer index)
  Index cols = 7;   ///< along y
  double x_min = -0.1;
  double y_min = -0.3;
  double dx = 0.1;
  double dy = 0.1;
  HeightFrame frame = HeightFrame::Absolute;
  YawAlignment yaw = YawAlignment::NoiseOnly;
  HeightReadout readout = HeightReadout::Mean4;  ///< the authors' scan read-out
  double base_offset = 0.5;    ///< RelativeToBase
  double relative_clip = 1.0;  ///< RelativeToBase
  Index size() const noexcept { return rows * cols; }
};

inline Status validate(const ElevationMapConfig& c) {
  if (c.rows < 1 || c.cols < 1 || c.rows * c.cols > 100000)
    return make_error(ErrorCode::OutOfRange, "rows x cols", "in [1, 100000]",
                      std::to_string(c.rows) + " x " + std::to_string(c.cols), "ElevationMapConfig");
  for (double v : {c.x_min, c.y_min, c.base_offset})
    if (!std::isfinite(v))
      return make_error(ErrorCode::NonFinite, "x_min/y_min/base_offset", "finite", "non-finite",
                        "ElevationMapConfig");
  if (!(c.dx > 0.0 && c.dy > 0.0 && std::isfinite(c.dx) && std::isfinite(c.dy)))
    return make_error(ErrorCode::OutOfRange, "dx/dy", "> 0", std::to_string(c.dx), "ElevationMapConfig");
  if (!(c.relative_clip > 0.0))
    return make_error(ErrorCode::OutOfRange, "relative_clip", "> 0", std::to_string(c.relative_clip),
                      "ElevationMapConfig");
  return {};
}

/// Where the map is taken: the robot's base position and yaw, and the map's noise (the
/// per-episode xy offset and yaw noise of height_noise.hpp, zero for a clean map).
struct MapPose {
  double x = 0, y = 0, z = 0;  ///< base position (world)
  double yaw = 0;              ///< robot yaw (rad)
  double yaw_noise = 0;        ///< added to (or used instead of) the yaw
  double offset_x = 0, offset_y = 0;
};

/// The yaw the map's grid is turned by (the robot's and/or the noise).
inline double map_yaw(const ElevationMapConfig& c, const MapPose& p) noexcept {
  return (c.yaw == YawAlignment::RobotYawPlusNoise ? p.yaw : 0.0) + p.yaw_noise;
}

/// World xy of map point (ix, iy) for the map's yaw given as its cosine and sine.
inline void map_point_world(const ElevationMapConfig& c, const MapPose& p, double cs, double sn, Index ix,
                            Index iy, double& wx, double& wy) noexcept {
  const double lx = c.x_min + static_cast<double>(ix) * c.dx;
  const double ly = c.y_min + static_cast<double>(iy) * c.dy;
  wx = p.x + cs * lx - sn * ly + p.offset_x;
  wy = p.y + sn * lx + cs * ly + p.offset_y;
}

/// World xy of map point (ix, iy).
inline void map_point_world(const ElevationMapConfig& c, const MapPose& p, Index ix, Index iy,
                            double& wx, double& wy) noexcept {
  const double yaw = map_yaw(c, p);
  map_point_world(c, p, std::cos(yaw), std::sin(yaw), ix, iy, wx, wy);
}

/// Samples the map into `out` (rows cols values, x outer), unscaled (metres), reading heights
/// from `height(x, y)` (any terrain: a heightfield, a simulator adapter's query). A non-finite
/// height reads 0.
template <class HeightFn>
CMOE_REALTIME void sample_elevation_map_with(const HeightFn& height, const ElevationMapConfig& c, const MapPose& p,
                                             VectorRef<float> out) noexcept {
  CMOE_ASSERT(out.size() == c.size(), "sample_elevation_map: output size");
  const double yaw = map_yaw(c, p);
  const double cs = std::cos(yaw), sn = std::sin(yaw);
  for (Index ix = 0; ix < c.rows; ++ix)
    for (Index iy = 0; iy < c.cols; ++iy) {
      double wx = 0, wy = 0;
      map_point_world(c, p, cs, sn, ix, iy, wx, wy);
      const double z = static_cast<double>(height(wx, wy));
      double v = z;
      if (c.frame == HeightFrame::RelativeToBase) v = std::clamp(p.z - c.base_offset - z, -c.relative_clip, c.relative_clip);
      out(ix * c.cols + iy) = static_cast<float>(std::isfinite(v) ? v : 0.0);
    }
}

/// Samples the map from a heightfield with the config's read-out.
CMOE_REALTIME inline void sample_elevation_map(const Heightfield& h, const ElevationMapConfig& c,
                                               const MapPose& p, VectorRef<float> out) noexcept {
  sample_elevation_map_with([&](double x, double y) { return height_at(h, x, y, c.readout); }, c, p, out);
}

/// Samples the map bilinearly from a heightfield (what a simulator's `terrain_height(x, y)`
/// over it returns, whatever the config's read-out), stepping the points' grid coordinates
/// along the map's rows and columns instead of computing each point's world position: equal to
/// sample_elevation_map_with over height_bilinear up to rounding (a few 1e-16 m of the grid
/// coordinates), at about a third of its cost. The task's fast path for adapters that expose
/// their heightfield.
CMOE_REALTIME inline void sample_elevation_map_bilinear(const Heightfield& h, const ElevationMapConfig& c,
                                                        const MapPose& p, VectorRef<float> out) noexcept {
  CMOE_ASSERT(out.size() == c.size(), "sample_elevation_map_bilinear: output size");
  const double yaw = map_yaw(c, p);
  const double cs = std::cos(yaw), sn = std::sin(yaw);
  const double inv = 1.0 / h.horizontal_scale;
  // grid coordinates of point (0, 0) and their steps per row (ix) and per column (iy)
  double wx0 = 0, wy0 = 0;
  map_point_world(c, p, cs, sn, 0, 0, wx0, wy0);
  const double gx0 = h.grid_x(wx0), gy0 = h.grid_y(wy0);
  const double gx_ix = cs * c.dx * inv, gy_ix = sn * c.dx * inv;
  const double gx_iy = -sn * c.dy * inv, gy_iy = cs * c.dy * inv;
  const double tx = static_cast<double>(h.nx() - 1), ty = static_cast<double>(h.ny() - 1);
  const Index nx = h.nx(), px_max = h.nx() - 2, py_max = h.ny() - 2;
  const float* H = h.heights.data();
  const bool relative = c.frame == HeightFrame::RelativeToBase;
  const double lift = p.z - c.base_offset, clip = c.relative_clip;
  const double limit = 1e15;  // grid coordinates beyond this (or NaN) take the scalar path
  const bool finite = std::abs(gx0) < limit && std::abs(gy0) < limit && std::abs(gx_ix) < 1e6 &&
                      std::abs(gy_ix) < 1e6 && std::abs(gx_iy) < 1e6 && std::abs(gy_iy) < 1e6 &&
                      c.rows < 1000000 && c.cols < 1000000;
  if (finite) {
    // blocks of 16 points in SIMD registers: grid coordinates, cells and weights, then the four
    // reads per point, then the blend (a point's row and column from its index: (i + 0.5) / cols
    // lies at least 0.5 / cols from an integer, far beyond rounding). Every coordinate is
    // finite here, so min and max need no NaN rule.
    using A = Eigen::Array<double, 16, 1>;
    const double cols = static_cast<double>(c.cols), inv_cols = 1.0 / cols;
    const Index n = c.size();
    A step;
    for (int t = 0; t < 16; ++t) step(t) = static_cast<double>(t);
    for (Index b0 = 0; b0 < n; b0 += 16) {
      const int m = static_cast<int>(std::min<Index>(16, n - b0));
      const A di = step + static_cast<double>(b0);
      const A fix = ((di + 0.5) * inv_cols).floor(), fiy = di - fix * cols;
      const A gx = gx0 + fix * gx_ix + fiy * gx_iy, gy = gy0 + fix * gy_ix + fiy * gy_iy;
      const A cx = gx.max(0.0).min(tx), cy = gy.max(0.0).min(ty);
      const A px = cx.floor().min(static_cast<double>(px_max)), py = cy.floor().min(static_cast<double>(py_max));
      const A fx = cx - px, fy = cy - py;
      const A cell = py * static_cast<double>(nx) + px;  // exact: below 2^53
      A h00, h10, h01, h11;
      for (int t = 0; t < m; ++t) {
        const float* c0 = H + static_cast<Index>(cell(t));
        h00(t) = c0[0], h10(t) = c0[1], h01(t) = c0[nx], h11(t) = c0[nx + 1];
      }
      for (int t = m; t < 16; ++t) h00(t) = h10(t) = h01(t) = h11(t) = 0.0;
      const A a = h00 * (1.0 - fx) + h10 * fx, b = h01 * (1.0 - fx) + h11 * fx;
      const A z = (a * (1.0 - fy) + b * fy).cast<float>().cast<double>();
      A v;
      if (relative) {
        const A d = lift - z;
        v = (d == d).select(d.max(-clip).min(clip), 0.0);  // a NaN height reads 0
      } else {
        v = z.isFinite().select(z, 0.0);
      }
      for (int t = 0; t < m; ++t) out(b0 + t) = static_cast<float>(v(t));
    }
    return;
  }
  for (Index ix = 0; ix < c.rows; ++ix) {
    const double fix = static_cast<double>(ix);
    for (Index iy = 0; iy < c.cols; ++iy) {
      const double fiy = static_cast<double>(iy);
      const double gx = gx0 + fix * gx_ix + fiy * gx_iy, gy = gy0 + fix * gy_ix + fiy * gy_iy;
      const double cx = gx >= 0.0 ? std::min(gx, tx) : 0.0;  // (NaN reads the first cell)
      const double cy = gy >= 0.0 ? std::min(gy, ty) : 0.0;
      const Index px = std::min(static_cast<Index>(cx), px_max), py = std::min(static_cast<Index>(cy), py_max);
      const double fx = cx - static_cast<double>(px), fy = cy - static_cast<double>(py);
      const float* c0 = H + py * nx + px;
      const float* c1 = c0 + nx;
      const double a = c0[0] * (1.0 - fx) + c0[1] * fx;
      const double b = c1[0] * (1.0 - fx) + c1[1] * fx;
      const double z = static_cast<double>(static_cast<float>(a * (1.0 - fy) + b * fy));
      const double v = relative ? std::clamp(p.z - c.base_offset - z, -c.relative_clip, c.relative_clip) : z;
      out(ix * c.cols + iy) = static_cast<float>(std::isfinite(v) ? v : 0.0);
    }
  }
}

}  // namespace cmoe
