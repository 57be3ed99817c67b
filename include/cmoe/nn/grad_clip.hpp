// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Global-norm gradient clipping, as torch.nn.utils.clip_grad_norm_ (2-norm):
///
///     total = sqrt(sum over all tensors of ||g||^2)
///     g *= min(1, max_norm / (total + 1e-6))
///
/// When the total norm is NaN or Inf the gradients are left untouched (PyTorch would scale them
/// into NaN); the non-finite norm is returned so the caller can skip the step and count it.

#include "cmoe/core/config.hpp"
#include "cmoe/nn/parameters.hpp"

#include <cmath>  // sqrt, isfinite

namespace cmoe {

/// The global 2-norm of all tensors in `grads` (accumulated in double).
template <class T>
double global_norm(const TensorList<T>& grads) noexcept {
  double sq = 0.0;
  for (const auto& g : grads) sq += g.flat().template cast<double>().squaredNorm();
  return std::sqrt(sq);
}

/// Scales `grads` so their global norm is at most `max_norm`; returns the norm before clipping.
template <class S>
double clip_grad_norm(const TensorList<S>& grads, double max_norm) noexcept {
  const double total = global_norm(grads);
  if (!std::isfinite(total)) return total;
  const double coef = max_norm / (total + 1e-6);
  if (coef < 1.0) {
    const S c = static_cast<S>(coef);
    for (const auto& g : grads) g.flat() *= c;
  }
  return total;
}

}  // namespace cmoe
