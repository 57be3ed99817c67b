// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Mean squared error as PyTorch's `F.mse_loss` (reduction "mean"): the mean over every
/// element, L = sum((a - b)^2) / (rows * cols), with dL/da = 2 (a - b) / (rows * cols).

#include "cmoe/core/config.hpp"
#include "cmoe/core/types.hpp"

namespace cmoe {

/// mean((a - b)^2) over all elements, accumulated in double.
template <class S>
double mse(const ConstMatrixRef<S>& a, const ConstMatrixRef<S>& b) noexcept {
  CMOE_ASSERT(a.rows() == b.rows() && a.cols() == b.cols(), "mse: shapes");
  if (a.size() == 0) return 0.0;
  return (a - b).template cast<double>().squaredNorm() / static_cast<double>(a.size());
}

/// Writes da = scale * 2 (a - b) / size: the gradient of `scale * mse(a, b)` with respect to a.
template <class S>
void mse_backward(const ConstMatrixRef<S>& a, const ConstMatrixRef<S>& b, MatrixRef<S> da,
                  S scale = S(1)) noexcept {
  CMOE_ASSERT(a.rows() == b.rows() && a.cols() == b.cols(), "mse_backward: shapes");
  CMOE_ASSERT(da.rows() == a.rows() && da.cols() == a.cols(), "mse_backward: da shape");
  const S k = scale * S(2) / static_cast<S>(a.size());
  da = k * (a - b);
}

}  // namespace cmoe
