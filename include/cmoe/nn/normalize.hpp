// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Column-wise L2 normalisation, as PyTorch's `F.normalize(x, dim=features)`:
///
///     y = x / max(||x||, eps),  eps = 1e-12
///
/// Backward: with n = ||x||, dx = (dy - y <y, dy>) / n when n > eps, and dx = dy / eps when
/// the norm was clamped.

#include "cmoe/core/config.hpp"
#include "cmoe/core/types.hpp"

#include <algorithm>  // max

namespace cmoe {

/// PyTorch's default epsilon for `F.normalize`.
inline constexpr double kNormalizeEps = 1e-12;

/// y = x / max(||x||_2, eps) per column (n x B). `y` may be the same storage as `x`.
template <class S>
CMOE_REALTIME void l2_normalize(const ConstMatrixRef<S>& x, MatrixRef<S> y,
                                S eps = S(kNormalizeEps)) noexcept {
  CMOE_ASSERT(x.rows() == y.rows() && x.cols() == y.cols(), "l2_normalize: shape");
  for (Index j = 0; j < x.cols(); ++j) {
    const S n = std::max(x.col(j).norm(), eps);
    y.col(j) = x.col(j) / n;
  }
}

/// Gradient of `l2_normalize`: needs the input `x`, its output `y` and dy; writes dx.
/// `dx` may alias `dy`.
template <class S>
CMOE_REALTIME void l2_normalize_backward(const ConstMatrixRef<S>& x, const ConstMatrixRef<S>& y,
                                         const ConstMatrixRef<S>& dy, MatrixRef<S> dx,
                                         S eps = S(kNormalizeEps)) noexcept {
  CMOE_ASSERT(x.rows() == y.rows() && x.cols() == y.cols(), "l2_normalize_backward: y shape");
  CMOE_ASSERT(x.rows() == dy.rows() && x.cols() == dy.cols(), "l2_normalize_backward: dy");
  CMOE_ASSERT(x.rows() == dx.rows() && x.cols() == dx.cols(), "l2_normalize_backward: dx");
  for (Index j = 0; j < x.cols(); ++j) {
    const S n = x.col(j).norm();
    if (n > eps) {
      const S dot = y.col(j).dot(dy.col(j));
      dx.col(j) = (dy.col(j) - y.col(j) * dot) / n;
    } else {
      dx.col(j) = dy.col(j) / eps;
    }
  }
}

}  // namespace cmoe
