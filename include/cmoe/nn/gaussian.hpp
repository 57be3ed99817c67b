// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Diagonal Gaussian action distribution N(mu, diag(sigma^2)), as rsl_rl's actor-critic uses
/// it: log-probabilities and entropies are summed over the action dimensions.
///
/// Per sample (column j), with n actions:
///
///     log p(a) = sum_i [ -(a_i - mu_i)^2 / (2 sigma_i^2) - log sigma_i - log sqrt(2 pi) ]
///     H        = sum_i [ 1/2 + log sqrt(2 pi) + log sigma_i ]
///     KL(old || new) = sum_i [ log(sigma_i / sigma_old_i + 1e-5)
///                              + (sigma_old_i^2 + (mu_old_i - mu_i)^2) / (2 sigma_i^2) - 1/2 ]
///
/// The KL is rsl_rl's expression (with its 1e-5 inside the log), used for the adaptive learning
/// rate. `sigma` is either one column shared by the batch (n x 1, the CMoE std parameter) or one
/// column per sample (n x B, e.g. the stored old std).
///
/// Gradients (written, not accumulated):
///
///     dlogp/dmu = (a - mu) / sigma^2      dlogp/dsigma = (a - mu)^2 / sigma^3 - 1 / sigma
///     dH/dsigma = 1 / sigma

#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/types.hpp"

#include <cmath>  // log

namespace cmoe {

namespace detail {
/// log(sqrt(2 pi)), the constant PyTorch's Normal uses.
inline constexpr double kLogSqrt2Pi = 0.91893853320467274178032973640562;

/// Column j of sigma, which has either one column (shared) or one per sample.
template <class M>
auto sigma_col(const M& sigma, Index j) noexcept {
  return sigma.col(sigma.cols() == 1 ? 0 : j);
}
}  // namespace detail

/// logp(j) = log N(actions(:, j); mu(:, j), sigma) summed over actions.
/// mu, actions: (n x B); sigma: (n x 1) or (n x B); logp: (B).
template <class S>
CMOE_REALTIME void gaussian_log_prob(const ConstMatrixRef<S>& mu, const ConstMatrixRef<S>& sigma,
                                     const ConstMatrixRef<S>& actions, VectorRef<S> logp) noexcept {
  CMOE_ASSERT(mu.rows() == actions.rows() && mu.cols() == actions.cols(), "log_prob: actions");
  CMOE_ASSERT(sigma.rows() == mu.rows() && (sigma.cols() == 1 || sigma.cols() == mu.cols()),
              "log_prob: sigma shape");
  CMOE_ASSERT(logp.size() == mu.cols(), "log_prob: output size");
  const S c = S(detail::kLogSqrt2Pi);
  for (Index j = 0; j < mu.cols(); ++j) {
    const auto s = detail::sigma_col(sigma, j).array();
    const auto d = actions.col(j).array() - mu.col(j).array();
    logp(j) = (-(d.square()) / (S(2) * s.square()) - s.log() - c).sum();
  }
}

/// Gradient of sum_j w_j logp_j with w = dlogp (B): writes dmu (n x B) and dsigma, where
/// dsigma has sigma's shape ((n x 1): summed over the batch, or (n x B)).
template <class S>
CMOE_REALTIME void gaussian_log_prob_backward(const ConstMatrixRef<S>& mu,
                                              const ConstMatrixRef<S>& sigma,
                                              const ConstMatrixRef<S>& actions,
                                              const ConstVectorRef<S>& dlogp, MatrixRef<S> dmu,
                                              MatrixRef<S> dsigma) noexcept {
  CMOE_ASSERT(dlogp.size() == mu.cols(), "log_prob_backward: dlogp size");
  CMOE_ASSERT(dmu.rows() == mu.rows() && dmu.cols() == mu.cols(), "log_prob_backward: dmu");
  CMOE_ASSERT(dsigma.rows() == sigma.rows() && dsigma.cols() == sigma.cols(),
              "log_prob_backward: dsigma shape");
  const bool shared = sigma.cols() == 1;
  if (shared) dsigma.setZero();
  for (Index j = 0; j < mu.cols(); ++j) {
    const auto s = detail::sigma_col(sigma, j).array();
    const auto d = actions.col(j).array() - mu.col(j).array();
    dmu.col(j) = (dlogp(j) * d / s.square()).matrix();
    const auto ds = dlogp(j) * (d.square() / s.cube() - s.inverse());
    if (shared) {
      dsigma.col(0) += ds.matrix();
    } else {
      dsigma.col(j) = ds.matrix();
    }
  }
}

/// Entropy summed over actions, per sample. sigma: (n x 1) or (n x B); entropy: (B).
template <class S>
CMOE_REALTIME void gaussian_entropy(const ConstMatrixRef<S>& sigma, VectorRef<S> entropy) noexcept {
  const S c = S(0.5) + S(detail::kLogSqrt2Pi);
  for (Index j = 0; j < entropy.size(); ++j)
    entropy(j) = (c + detail::sigma_col(sigma, j).array().log()).sum();
}

/// Gradient of sum_j w_j H_j with w = dentropy (B): writes dsigma (sigma's shape).
template <class S>
CMOE_REALTIME void gaussian_entropy_backward(const ConstMatrixRef<S>& sigma,
                                             const ConstVectorRef<S>& dentropy,
                                             MatrixRef<S> dsigma) noexcept {
  CMOE_ASSERT(dsigma.rows() == sigma.rows() && dsigma.cols() == sigma.cols(),
              "entropy_backward: dsigma shape");
  if (sigma.cols() == 1) {
    dsigma.col(0) = (dentropy.sum() * sigma.col(0).array().inverse()).matrix();
  } else {
    for (Index j = 0; j < sigma.cols(); ++j)
      dsigma.col(j) = (dentropy(j) * sigma.col(j).array().inverse()).matrix();
  }
}

/// rsl_rl's KL(old || new) per sample. mu_old, mu: (n x B); sigma_old, sigma: (n x 1) or (n x B).
template <class S>
CMOE_REALTIME void gaussian_kl(const ConstMatrixRef<S>& mu_old, const ConstMatrixRef<S>& sigma_old,
                               const ConstMatrixRef<S>& mu, const ConstMatrixRef<S>& sigma,
                               VectorRef<S> kl) noexcept {
  CMOE_ASSERT(mu_old.rows() == mu.rows() && mu_old.cols() == mu.cols(), "kl: mu shapes");
  CMOE_ASSERT(kl.size() == mu.cols(), "kl: output size");
  for (Index j = 0; j < mu.cols(); ++j) {
    const auto so = detail::sigma_col(sigma_old, j).array();
    const auto s = detail::sigma_col(sigma, j).array();
    const auto dm = mu_old.col(j).array() - mu.col(j).array();
    kl(j) = ((s / so + S(1e-5)).log() + (so.square() + dm.square()) / (S(2) * s.square()) - S(0.5))
                .sum();
  }
}

/// actions = mu + sigma * eps with eps ~ N(0, I) drawn from `rng`, column by column.
template <class S>
CMOE_REALTIME void gaussian_sample(Rng& rng, const ConstMatrixRef<S>& mu,
                                   const ConstMatrixRef<S>& sigma, MatrixRef<S> actions) noexcept {
  CMOE_ASSERT(actions.rows() == mu.rows() && actions.cols() == mu.cols(), "sample: shape");
  for (Index j = 0; j < mu.cols(); ++j) {
    const auto s = detail::sigma_col(sigma, j);
    for (Index i = 0; i < mu.rows(); ++i)
      actions(i, j) = mu(i, j) + s(i) * static_cast<S>(rng.normal());
  }
}

}  // namespace cmoe
