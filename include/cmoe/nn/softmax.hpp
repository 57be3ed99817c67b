// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Column-wise softmax and log-softmax (each column of a features x batch matrix is one
/// distribution), stable under large logits, and their vector-Jacobian products.
///
///     softmax(x)_i     = exp(x_i - m) / sum_j exp(x_j - m),           m = max_j x_j
///     log_softmax(x)_i = x_i - m - log sum_j exp(x_j - m)
///     softmax backward:     dx = y * (dy - <dy, y>)
///     log_softmax backward: dx = dy - exp(y) * sum(dy)

#include "cmoe/core/config.hpp"
#include "cmoe/core/types.hpp"

#include <cmath>  // log

namespace cmoe {

/// y = softmax(x) per column (n x B). `y` may be the same storage as `x`.
template <class S>
CMOE_REALTIME void softmax(const ConstMatrixRef<S>& x, MatrixRef<S> y) noexcept {
  CMOE_ASSERT(x.rows() == y.rows() && x.cols() == y.cols(), "softmax: shape");
  for (Index j = 0; j < x.cols(); ++j) {
    const S m = x.col(j).maxCoeff();
    y.col(j) = (x.col(j).array() - m).exp().matrix();
    y.col(j) /= y.col(j).sum();
  }
}

/// y = log_softmax(x) per column (n x B). `y` may be the same storage as `x`.
template <class S>
CMOE_REALTIME void log_softmax(const ConstMatrixRef<S>& x, MatrixRef<S> y) noexcept {
  CMOE_ASSERT(x.rows() == y.rows() && x.cols() == y.cols(), "log_softmax: shape");
  for (Index j = 0; j < x.cols(); ++j) {
    const S m = x.col(j).maxCoeff();
    const S lse = std::log((x.col(j).array() - m).exp().sum());
    y.col(j) = (x.col(j).array() - m - lse).matrix();
  }
}

/// dx = y * (dy - <dy, y>) per column, where y = softmax(x). `dx` may alias `dy`.
template <class S>
CMOE_REALTIME void softmax_backward(const ConstMatrixRef<S>& y, const ConstMatrixRef<S>& dy,
                                    MatrixRef<S> dx) noexcept {
  CMOE_ASSERT(y.rows() == dy.rows() && y.cols() == dy.cols(), "softmax_backward: dy shape");
  CMOE_ASSERT(y.rows() == dx.rows() && y.cols() == dx.cols(), "softmax_backward: dx shape");
  for (Index j = 0; j < y.cols(); ++j) {
    const S dot = y.col(j).dot(dy.col(j));
    dx.col(j) = (y.col(j).array() * (dy.col(j).array() - dot)).matrix();
  }
}

/// dx = dy - softmax(x) * sum(dy) per column, where y = log_softmax(x). `dx` may alias `dy`.
template <class S>
CMOE_REALTIME void log_softmax_backward(const ConstMatrixRef<S>& y, const ConstMatrixRef<S>& dy,
                                        MatrixRef<S> dx) noexcept {
  CMOE_ASSERT(y.rows() == dy.rows() && y.cols() == dy.cols(), "log_softmax_backward: dy shape");
  CMOE_ASSERT(y.rows() == dx.rows() && y.cols() == dx.cols(), "log_softmax_backward: dx shape");
  for (Index j = 0; j < y.cols(); ++j) {
    const S sum = dy.col(j).sum();
    dx.col(j) = (dy.col(j).array() - y.col(j).array().exp() * sum).matrix();
  }
}

}  // namespace cmoe
