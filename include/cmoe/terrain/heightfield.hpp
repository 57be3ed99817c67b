// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// A terrain heightfield: heights (m) on a regular grid, cell (i, j) at world
/// (origin_x + i s, origin_y + j s), i along x (rows of the matrix), j along y, s the horizontal
/// scale (0.05 m in the authors' terrain, 0.1 m in legged_gym's).
///
/// Read-outs at a world point (x, y), with gx = (x - origin_x) / s, gy likewise, and the cell
/// (px, py) = (floor(gx), floor(gy)) clamped so that px + 1 and py + 1 exist (as legged_gym's
/// `.long()` and clip do):
///
///   Nearest   h[round(gx), round(gy)]
///   Min3      min(h[px, py], h[px+1, py], h[px, py+1])            legged_gym's _get_heights
///   Mean3     (h[px, py] + h[px+1, py] + h[px, py+1]) / 3         the authors' feet heights
///   Mean4     (2 h[px, py] + h[px+1, py] + h[px-1, py]) / 4       the authors' scan read-out, as
///                                                                  their code writes it
///   Bilinear  bilinear interpolation of the four surrounding cells
///
/// Points outside the grid read the nearest border cell. The edge mask marks cells next to a
/// vertical face (a height jump above a threshold between neighbours), dilated by a radius, as
/// the authors' feet-edge term uses it.

#include "cmoe/core/config.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"

#include <algorithm>  // clamp, max, min
#include <cmath>      // floor, isfinite, lround, abs
#include <cstdint>    // uint8_t
#include <string>     // to_string
#include <vector>     // vector

namespace cmoe {

/// How a height is read at a point between cells.
enum class HeightReadout { Nearest, Min3, Mean3, Mean4, Bilinear };

inline const char* to_string(HeightReadout r) noexcept {
  switch (r) {
    case HeightReadout::Nearest: return "nearest";
    case HeightReadout::Min3: return "min3";
    case HeightReadout::Mean3: return "mean3";
    case HeightReadout::Mean4: return "mean4";
    case HeightReadout::Bilinear: return "bilinear";
  }
  return "nearest";
}

/// Heights on a grid (see the file comment for the conventions).
struct Heightfield {
  Matrix<float> heights;          ///< (nx x ny) metres; row i is x, column j is y
  double horizontal_scale = 0.05;  ///< metres per cell
  double origin_x = 0.0;           ///< world x of cell (0, *)
  double origin_y = 0.0;           ///< world y of cell (*, 0)

  Index nx() const noexcept { return heights.rows(); }
  Index ny() const noexcept { return heights.cols(); }
  double length_x() const noexcept { return static_cast<double>(nx()) * horizontal_scale; }
  double length_y() const noexcept { return static_cast<double>(ny()) * horizontal_scale; }
  /// Continuous grid coordinates of a world point.
  double grid_x(double x) const noexcept { return (x - origin_x) / horizontal_scale; }
  double grid_y(double y) const noexcept { return (y - origin_y) / horizontal_scale; }
  /// World coordinates of a cell.
  double world_x(Index i) const noexcept { return origin_x + static_cast<double>(i) * horizontal_scale; }
  double world_y(Index j) const noexcept { return origin_y + static_cast<double>(j) * horizontal_scale; }
  /// True when (x, y) lies on the grid (cells [0, n-1] in both directions).
  bool contains(double x, double y) const noexcept {
    const double gx = grid_x(x), gy = grid_y(y);
    return gx >= 0.0 && gy >= 0.0 && gx <= double(nx() - 1) && gy <= double(ny() - 1);
  }
  float at(Index i, Index j) const noexcept { return heights(i, j); }
};

/// A flat heightfield of nx x ny cells (each at least 2) at `height`.
inline Heightfield make_heightfield(Index nx, Index ny, double horizontal_scale = 0.05,
                                    double origin_x = 0.0, double origin_y = 0.0,
                                    float height = 0.0f) {
  CMOE_ASSERT(nx >= 2 && ny >= 2 && horizontal_scale > 0.0, "make_heightfield: sizes");
  Heightfield h;
  h.heights = Matrix<float>::Constant(nx, ny, height);
  h.horizontal_scale = horizontal_scale;
  h.origin_x = origin_x;
  h.origin_y = origin_y;
  return h;
}

/// Checks a heightfield: at least 2 x 2 cells, a positive finite scale, finite heights.
inline Status validate(const Heightfield& h) {
  if (h.nx() < 2 || h.ny() < 2)
    return make_error(ErrorCode::InvalidArgument, "heights", "at least 2 x 2 cells",
                      std::to_string(h.nx()) + " x " + std::to_string(h.ny()));
  if (!(std::isfinite(h.horizontal_scale) && h.horizontal_scale > 0.0))
    return make_error(ErrorCode::OutOfRange, "horizontal_scale", "> 0",
                      std::to_string(h.horizontal_scale));
  if (!std::isfinite(h.origin_x) || !std::isfinite(h.origin_y))
    return make_error(ErrorCode::NonFinite, "origin", "finite", "non-finite");
  if (!h.heights.allFinite())
    return make_error(ErrorCode::NonFinite, "heights", "finite heights", "NaN or Inf");
  return {};
}

namespace detail {
inline Index clamp_index(double g, Index lo, Index hi) noexcept {
  if (!(g >= static_cast<double>(lo))) return lo;  // also NaN
  if (g >= static_cast<double>(hi)) return hi;
  return static_cast<Index>(g);
}

/// Hints the cache to load the cells within `r` metres (a square) of world (x, y): the heights a
/// robot's map and feet read there. Non-finite or off-grid centres are clamped onto the grid.
inline void prefetch_region(const Heightfield& h, double x, double y, double r) noexcept {
  const Index nx = h.nx(), ny = h.ny();
  if (nx < 2 || ny < 2 || !(r > 0)) return;
  const double cells = r / h.horizontal_scale;
  const Index i0 = clamp_index(h.grid_x(x) - cells, 0, nx - 1), i1 = clamp_index(h.grid_x(x) + cells + 1, 0, nx - 1);
  const Index j0 = clamp_index(h.grid_y(y) - cells, 0, ny - 1), j1 = clamp_index(h.grid_y(y) + cells + 1, 0, ny - 1);
  const float* H = h.heights.data();
  for (Index j = j0; j <= j1; ++j)  // column j holds the cells along x
    prefetch_bytes(H + j * nx + i0, sizeof(float) * static_cast<std::size_t>(i1 - i0 + 1));
}
}  // namespace detail

/// The bilinear height at world (x, y): height_at(h, x, y, HeightReadout::Bilinear), the read-out
/// simulators query per contact point (no dispatch; the point clamped onto the grid first).
CMOE_REALTIME inline float height_bilinear(const Heightfield& h, double x, double y) noexcept {
  const double gx = h.grid_x(x), gy = h.grid_y(y);
  const double tx = static_cast<double>(h.nx() - 1), ty = static_cast<double>(h.ny() - 1);
  const double cx = gx >= 0.0 ? std::min(gx, tx) : 0.0;  // (NaN reads the first cell)
  const double cy = gy >= 0.0 ? std::min(gy, ty) : 0.0;
  const Index px = std::min(static_cast<Index>(cx), h.nx() - 2);
  const Index py = std::min(static_cast<Index>(cy), h.ny() - 2);
  const double fx = cx - static_cast<double>(px), fy = cy - static_cast<double>(py);
  const float* c0 = h.heights.data() + py * h.nx() + px;  // column py (heights is column-major)
  const float* c1 = c0 + h.nx();
  const double a = c0[0] * (1.0 - fx) + c0[1] * fx;
  const double b = c1[0] * (1.0 - fx) + c1[1] * fx;
  return static_cast<float>(a * (1.0 - fy) + b * fy);
}

/// The height at world (x, y) by the chosen read-out (see the file comment). Non-finite
/// coordinates read cell (0, 0).
CMOE_REALTIME inline float height_at(const Heightfield& h, double x, double y,
                                     HeightReadout r = HeightReadout::Bilinear) noexcept {
  if (r == HeightReadout::Bilinear) return height_bilinear(h, x, y);
  const double gx = h.grid_x(x), gy = h.grid_y(y);
  const Index nx = h.nx(), ny = h.ny();
  const Index px = detail::clamp_index(std::floor(gx), 0, nx - 2);
  const Index py = detail::clamp_index(std::floor(gy), 0, ny - 2);
  const auto& H = h.heights;
  switch (r) {
    case HeightReadout::Nearest: {
      const Index i = detail::clamp_index(std::floor(gx + 0.5), 0, nx - 1);
      const Index j = detail::clamp_index(std::floor(gy + 0.5), 0, ny - 1);
      return H(i, j);
    }
    case HeightReadout::Min3: return std::min({H(px, py), H(px + 1, py), H(px, py + 1)});
    case HeightReadout::Mean3: return (H(px, py) + H(px + 1, py) + H(px, py + 1)) / 3.0f;
    case HeightReadout::Mean4: {
      const Index pm = px > 0 ? px - 1 : 0;
      return (2.0f * H(px, py) + H(px + 1, py) + H(pm, py)) / 4.0f;
    }
    case HeightReadout::Bilinear: break;  // (above)
  }
  return H(px, py);
}

/// Cells next to a vertical face: |h(i, j) - h(neighbour)| > jump for a 4-neighbour, then
/// dilated by `radius` cells (a (2 radius + 1)^2 square, as scipy's binary_dilation with a
/// square structure). 1 = edge. The authors use a 0.05 m dilation on a 0.05 m grid (radius 1).
inline Matrix<std::uint8_t> edge_mask(const Heightfield& h, double jump = 0.1, Index radius = 1) {
  const Index nx = h.nx(), ny = h.ny();
  Matrix<std::uint8_t> face = Matrix<std::uint8_t>::Zero(nx, ny);
  const auto& H = h.heights;
  for (Index i = 0; i < nx; ++i)
    for (Index j = 0; j < ny; ++j) {
      const float v = H(i, j);
      const bool e = (i + 1 < nx && std::abs(H(i + 1, j) - v) > jump) ||
                     (i > 0 && std::abs(H(i - 1, j) - v) > jump) ||
                     (j + 1 < ny && std::abs(H(i, j + 1) - v) > jump) ||
                     (j > 0 && std::abs(H(i, j - 1) - v) > jump);
      face(i, j) = e ? 1 : 0;
    }
  if (radius <= 0) return face;
  // separable dilation: along x, then along y
  Matrix<std::uint8_t> tmp = Matrix<std::uint8_t>::Zero(nx, ny), out = Matrix<std::uint8_t>::Zero(nx, ny);
  for (Index j = 0; j < ny; ++j)
    for (Index i = 0; i < nx; ++i)
      if (face(i, j))
        for (Index k = std::max<Index>(0, i - radius); k <= std::min(nx - 1, i + radius); ++k) tmp(k, j) = 1;
  for (Index i = 0; i < nx; ++i)
    for (Index j = 0; j < ny; ++j)
      if (tmp(i, j))
        for (Index k = std::max<Index>(0, j - radius); k <= std::min(ny - 1, j + radius); ++k) out(i, k) = 1;
  return out;
}

}  // namespace cmoe
