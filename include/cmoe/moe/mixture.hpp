// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Mixture of experts: N expert networks on one input, mixed per sample by weights w (N x B):
///
///     y(:, j) = sum_i w(i, j) f_i(x(:, j))
///
/// Backward, for dL/dy: dL/df_i(:, j) = w(i, j) dL/dy(:, j) and dL/dw(i, j) = <f_i(:, j), dL/dy(:,
/// j)>.
///
/// Expert ablation (the paper's experiment, inference only): `ExpertAblation{i}` drops expert
/// i's contribution while the other experts keep their weights (y = sum_{k != i} w_k f_k, the
/// weights then sum to 1 - w_i); with `renormalize` the remaining weights are divided by
/// 1 - w_i so they sum to 1 again (when w_i = 1 the remaining experts share equally).

#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/nn/mlp.hpp"

#include <string>  // string, to_string
#include <vector>  // vector

namespace cmoe {

/// Which expert to remove at inference, and how.
struct ExpertAblation {
  Index drop = -1;           ///< expert index to remove; -1: none
  bool renormalize = false;  ///< rescale the remaining weights to sum to 1
};

/// Applies an ablation to weights w (N x B) in place.
template <class S>
CMOE_REALTIME void apply_ablation(const ExpertAblation& a, MatrixRef<S> w) noexcept {
  if (a.drop < 0 || a.drop >= w.rows()) return;
  for (Index j = 0; j < w.cols(); ++j) {
    const S wi = w(a.drop, j);
    w(a.drop, j) = S(0);
    if (!a.renormalize) continue;
    const S rest = S(1) - wi;
    if (rest > S(0)) {
      w.col(j) /= rest;
    } else if (w.rows() > 1) {
      w.col(j).setConstant(S(1) / static_cast<S>(w.rows() - 1));
      w(a.drop, j) = S(0);
    }
  }
}

/// N expert networks of the same input and output size.
template <class S>
struct MixtureOfExperts {
  using Scalar = S;
  std::vector<Mlp<S>> experts;

  Index n_experts() const noexcept { return static_cast<Index>(experts.size()); }
  Index n_in() const noexcept { return experts.empty() ? 0 : experts.front().n_in(); }
  Index n_out() const noexcept { return experts.empty() ? 0 : experts.front().n_out(); }

  /// Names "<prefix><i>.<layer>..." (the authors' names differ; composites name their experts).
  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    for (std::size_t i = 0; i < self.experts.size(); ++i)
      Mlp<S>::visit(self.experts[i], prefix + std::to_string(i) + ".", f);
  }
};

template <class S>
struct MixtureOfExpertsGrad {
  using Scalar = S;
  std::vector<MlpGrad<S>> experts;
  MixtureOfExpertsGrad() = default;
  explicit MixtureOfExpertsGrad(const MixtureOfExperts<S>& m) {
    for (const auto& e : m.experts) experts.emplace_back(e);
  }
  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    for (std::size_t i = 0; i < self.experts.size(); ++i)
      MlpGrad<S>::visit(self.experts[i], prefix + std::to_string(i) + ".", f);
  }
};

template <class S>
MixtureOfExpertsGrad<S> make_grad(const MixtureOfExperts<S>& m) {
  return MixtureOfExpertsGrad<S>(m);
}

template <class S>
struct MixtureWorkspace {
  Index batch = 0;
  std::vector<MlpWorkspace<S>> experts;  ///< one per expert; f_i is experts[i]'s output
  Matrix<S> weights;                     ///< the weights used, after any ablation (N x max_batch)
  Matrix<S> out;                         ///< y (n_out x max_batch)
  Matrix<S> d_expert;                    ///< backward scratch (n_out x max_batch)
};

template <class S>
MixtureWorkspace<S> make_workspace(const MixtureOfExperts<S>& m, Index max_batch) {
  MixtureWorkspace<S> ws;
  for (const auto& e : m.experts) ws.experts.push_back(make_workspace(e, max_batch));
  ws.weights = Matrix<S>::Zero(m.n_experts(), max_batch);
  ws.out = Matrix<S>::Zero(m.n_out(), max_batch);
  ws.d_expert = Matrix<S>::Zero(m.n_out(), max_batch);
  return ws;
}

/// y = sum_i w_i f_i(x) for x (n_in x B) and weights (N x B); stored in `ws.out`.
/// Allocation-free at batch 1.
template <class S>
CMOE_REALTIME auto forward(const MixtureOfExperts<S>& m, MixtureWorkspace<S>& ws,
                           const ConstMatrixRef<S>& x, const ConstMatrixRef<S>& weights,
                           const ExpertAblation& ablation = {}) noexcept {
  const Index B = x.cols();
  CMOE_ASSERT(weights.rows() == m.n_experts() && weights.cols() == B, "mixture: weights shape");
  ws.batch = B;
  auto w = ws.weights.leftCols(B);
  w = weights;
  apply_ablation<S>(ablation, w);
  auto y = ws.out.leftCols(B);
  y.setZero();
  for (Index i = 0; i < m.n_experts(); ++i) {
    const auto iu = static_cast<std::size_t>(i);
    if (ablation.drop == i) continue;  // its weight is zero: skip the work
    const auto fi = forward(m.experts[iu], ws.experts[iu], x);
    for (Index j = 0; j < B; ++j) y.col(j) += w(i, j) * fi.col(j);
  }
  return ws.out.leftCols(B);
}

namespace detail {
template <class S>
void mixture_backward(const MixtureOfExperts<S>& m, MixtureWorkspace<S>& ws,
                      const ConstMatrixRef<S>& dy, MixtureOfExpertsGrad<S>& grad,
                      MatrixRef<S>* d_weights) noexcept {
  const Index B = ws.batch;
  CMOE_ASSERT(dy.rows() == m.n_out() && dy.cols() == B, "mixture backward: dy shape");
  CMOE_ASSERT(
      d_weights == nullptr || (d_weights->rows() == m.n_experts() && d_weights->cols() == B),
      "mixture backward: d_weights shape");
  const auto w = ws.weights.leftCols(B);
  for (Index i = 0; i < m.n_experts(); ++i) {
    const auto iu = static_cast<std::size_t>(i);
    const auto fi = output(ws.experts[iu]);
    if (d_weights != nullptr)
      for (Index j = 0; j < B; ++j) (*d_weights)(i, j) = fi.col(j).dot(dy.col(j));
    auto d = ws.d_expert.leftCols(B);
    for (Index j = 0; j < B; ++j) d.col(j) = w(i, j) * dy.col(j);
    backward(m.experts[iu], ws.experts[iu], d, grad.experts[iu]);
  }
}
}  // namespace detail

/// Back-propagates dL/dy (n_out x B) into every expert's gradient (the weights are treated as
/// constants). Training path: the last forward must have had no ablation.
template <class S>
void backward(const MixtureOfExperts<S>& m, MixtureWorkspace<S>& ws, const ConstMatrixRef<S>& dy,
              MixtureOfExpertsGrad<S>& grad) noexcept {
  detail::mixture_backward(m, ws, dy, grad, nullptr);
}

/// As above, and writes dL/dw (N x B) into `d_weights`.
template <class S>
void backward(const MixtureOfExperts<S>& m, MixtureWorkspace<S>& ws, const ConstMatrixRef<S>& dy,
              MixtureOfExpertsGrad<S>& grad, MatrixRef<S> d_weights) noexcept {
  detail::mixture_backward(m, ws, dy, grad, &d_weights);
}

}  // namespace cmoe
