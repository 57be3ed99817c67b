// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// rsl_rl's empirical observation normaliser (EmpiricalNormalization): running mean and
/// variance per feature, updated from batches in training.
///
///     y = (x - mean) / (std + eps),   eps = 1e-2
///
/// Update from a batch X (n x B) with batch mean mu_x and biased variance var_x:
///
///     count += B;  rate = B / count;  delta = mu_x - mean
///     mean  += rate * delta
///     var   += rate * (var_x - var + delta * (mu_x - mean))      (mean already updated)
///     std    = sqrt(var)
///
/// Updates stop once `count >= until` (when `until` is set).

#include "cmoe/core/config.hpp"
#include "cmoe/core/types.hpp"

#include <cmath>    // sqrt
#include <cstdint>  // int64_t
#include <string>   // string

namespace cmoe {

template <class S>
struct EmpiricalNormalizer {
  using Scalar = S;

  Vector<S> mean;           ///< running mean (n)
  Vector<S> var;            ///< running variance (n)
  Vector<S> stddev;         ///< sqrt(var) (n)
  std::int64_t count = 0;   ///< samples seen
  double eps = 1e-2;        ///< added to std in the denominator
  std::int64_t until = -1;  ///< stop updating at this count; -1: never stop

  EmpiricalNormalizer() = default;
  explicit EmpiricalNormalizer(Index n, double eps_ = 1e-2, std::int64_t until_ = -1)
      : mean(Vector<S>::Zero(n)),
        var(Vector<S>::Ones(n)),
        stddev(Vector<S>::Ones(n)),
        eps(eps_),
        until(until_) {}

  Index size() const noexcept { return mean.size(); }

  /// Buffers under rsl_rl's names ("_mean", "_var", "_std"; the count is kept apart).
  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    f(prefix + "_mean", self.mean);
    f(prefix + "_var", self.var);
    f(prefix + "_std", self.stddev);
  }
};

/// y = (x - mean) / (std + eps) per column (n x B). `y` may be the same storage as `x`.
template <class S>
CMOE_REALTIME void normalize(const EmpiricalNormalizer<S>& nz, const ConstMatrixRef<S>& x,
                             MatrixRef<S> y) noexcept {
  CMOE_ASSERT(x.rows() == nz.size() && y.rows() == x.rows() && y.cols() == x.cols(),
              "normalize: shape");
  const S eps = static_cast<S>(nz.eps);
  for (Index j = 0; j < x.cols(); ++j)
    y.col(j) = ((x.col(j) - nz.mean).array() / (nz.stddev.array() + eps)).matrix();
}

/// x = y * (std + eps) + mean per column, the inverse of `normalize`.
template <class S>
CMOE_REALTIME void denormalize(const EmpiricalNormalizer<S>& nz, const ConstMatrixRef<S>& y,
                               MatrixRef<S> x) noexcept {
  CMOE_ASSERT(y.rows() == nz.size() && x.rows() == y.rows() && x.cols() == y.cols(),
              "denormalize: shape");
  const S eps = static_cast<S>(nz.eps);
  for (Index j = 0; j < y.cols(); ++j)
    x.col(j) = (y.col(j).array() * (nz.stddev.array() + eps)).matrix() + nz.mean;
}

/// dx = dy / (std + eps): the gradient of `normalize` with respect to its input.
template <class S>
CMOE_REALTIME void normalize_backward(const EmpiricalNormalizer<S>& nz, const ConstMatrixRef<S>& dy,
                                      MatrixRef<S> dx) noexcept {
  const S eps = static_cast<S>(nz.eps);
  for (Index j = 0; j < dy.cols(); ++j)
    dx.col(j) = (dy.col(j).array() / (nz.stddev.array() + eps)).matrix();
}

/// Folds the batch X (n x B) into the running statistics (no-op for B = 0 or once `until` is
/// reached). Allocation-free.
template <class S>
void update(EmpiricalNormalizer<S>& nz, const ConstMatrixRef<S>& x) noexcept {
  CMOE_ASSERT(x.rows() == nz.size(), "normalizer update: shape");
  const Index B = x.cols();
  if (B == 0) return;
  if (nz.until >= 0 && nz.count >= nz.until) return;
  nz.count += B;
  const S rate = static_cast<S>(static_cast<double>(B) / static_cast<double>(nz.count));
  const S inv_b = S(1) / static_cast<S>(B);
  for (Index i = 0; i < nz.size(); ++i) {
    const auto row = x.row(i).array();
    const S mean_x = row.sum() * inv_b;
    const S var_x = (row - mean_x).square().sum() * inv_b;
    const S delta = mean_x - nz.mean(i);
    nz.mean(i) += rate * delta;
    nz.var(i) += rate * (var_x - nz.var(i) + delta * (mean_x - nz.mean(i)));
    nz.stddev(i) = std::sqrt(nz.var(i));
  }
}

}  // namespace cmoe
