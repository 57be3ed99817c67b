// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Generalised advantage estimation as rsl_rl computes it (RolloutStorage.compute_returns),
/// for samples laid out step-major (column t N + e):
///
///     delta_t = r_t + gamma (1 - d_t) V_{t+1} - V_t         V_T = the bootstrap values
///     A_t     = delta_t + gamma lambda (1 - d_t) A_{t+1}     A_T = 0
///     R_t     = A_t + V_t
///     A       = R - V, then (A - mean) / (std + 1e-8) over the whole batch (unbiased std)
///
/// d_t is the done flag of step t (the episode ended there, by termination or truncation; the
/// time-out bootstrap is already in r_t, see rollout_storage.hpp). The arithmetic runs in the
/// storage's scalar in rsl_rl's operand order; the batch mean and std are accumulated in double.

#include "cmoe/core/config.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/rl/rollout_storage.hpp"

#include <cmath>  // sqrt

namespace cmoe {

/// Returns and (unnormalised) advantages of T N samples. rewards, values, dones: (1 x T N);
/// last_values: (1 x N), the values of the observations after the last step.
template <class S>
void compute_gae(const ConstMatrixRef<S>& rewards, const ConstMatrixRef<S>& values,
                 const ConstMatrixRef<S>& dones, const ConstMatrixRef<S>& last_values,
                 double gamma, double lambda, MatrixRef<S> returns,
                 MatrixRef<S> advantages) noexcept {
  const Index N = last_values.cols();
  CMOE_ASSERT(N >= 1 && rewards.cols() % N == 0, "compute_gae: T N samples");
  CMOE_ASSERT(values.cols() == rewards.cols() && dones.cols() == rewards.cols() &&
                  returns.cols() == rewards.cols() && advantages.cols() == rewards.cols(),
              "compute_gae: sizes");
  const Index T = rewards.cols() / N;
  const S g = static_cast<S>(gamma), l = static_cast<S>(lambda);
  for (Index e = 0; e < N; ++e) {
    S advantage = S(0);
    for (Index t = T - 1; t >= 0; --t) {
      const Index k = t * N + e;
      const S next_value = t == T - 1 ? last_values(0, e) : values(0, k + N);
      const S not_done = S(1) - dones(0, k);
      const S delta = rewards(0, k) + not_done * g * next_value - values(0, k);
      advantage = delta + not_done * g * l * advantage;
      returns(0, k) = advantage + values(0, k);
    }
  }
  advantages = returns - values;
}

/// (A - mean) / (std + eps) in place over a row (1 x n), std unbiased (torch.std); a single
/// sample is only centred.
template <class S>
void normalize_advantages(MatrixRef<S> advantages, double eps = 1e-8) noexcept {
  CMOE_ASSERT(advantages.rows() == 1, "normalize_advantages: one row");
  const Index n = advantages.cols();
  if (n == 0) return;
  double mean = 0.0;
  for (Index i = 0; i < n; ++i) mean += static_cast<double>(advantages(0, i));
  mean /= static_cast<double>(n);
  double sq = 0.0;
  for (Index i = 0; i < n; ++i) {
    const double d = static_cast<double>(advantages(0, i)) - mean;
    sq += d * d;
  }
  const double std = n > 1 ? std::sqrt(sq / static_cast<double>(n - 1)) : 0.0;
  const S m = static_cast<S>(mean), s = static_cast<S>(std + eps);
  advantages = ((advantages.array() - m) / s).matrix();
}

/// compute_gae into the storage, then (optionally) normalises its advantages over the batch.
template <class S>
void compute_returns(RolloutStorage<S>& r, const ConstMatrixRef<S>& last_values, double gamma,
                     double lambda, bool normalize = true) noexcept {
  compute_gae<S>(r.rewards, r.values, r.dones, last_values, gamma, lambda, r.returns,
                 r.advantages);
  if (normalize) normalize_advantages<S>(r.advantages);
}

}  // namespace cmoe
