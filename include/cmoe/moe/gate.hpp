// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The gating network: an Mlp whose logits go through a softmax over the experts,
///
///     w = softmax(net(x))          (n_experts), sum_i w_i = 1
///
/// as the authors' `gating_network = Sequential(Linear, ELU, Linear, Softmax)`: 157 -> 128 -> 5.
/// The softmax is inside the gate, so its state_dict names are the Mlp's ("0.*", "2.*").

#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/nn/mlp.hpp"
#include "cmoe/nn/softmax.hpp"

#include <string>  // string
#include <vector>  // vector

namespace cmoe {

/// Parameters of a gate.
template <class S>
struct Gate {
  using Scalar = S;
  Mlp<S> net;  ///< n_in -> hidden... -> n_experts (logits)

  Gate() = default;
  /// Zero gate: n_in -> hidden... -> n_experts with `activation` between layers.
  Gate(Index n_in, const std::vector<Index>& hidden, Index n_experts,
       Activation activation = Activation::ELU) {
    std::vector<Index> dims = {n_in};
    dims.insert(dims.end(), hidden.begin(), hidden.end());
    dims.push_back(n_experts);
    net = Mlp<S>(dims, activation, Activation::Identity);
  }
  Index n_in() const noexcept { return net.n_in(); }
  Index n_experts() const noexcept { return net.n_out(); }

  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    Mlp<S>::visit(self.net, prefix, f);
  }
};

template <class S>
struct GateGrad {
  using Scalar = S;
  MlpGrad<S> net;
  GateGrad() = default;
  explicit GateGrad(const Gate<S>& g) : net(g.net) {}
  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    MlpGrad<S>::visit(self.net, prefix, f);
  }
};

template <class S>
GateGrad<S> make_grad(const Gate<S>& g) {
  return GateGrad<S>(g);
}

template <class S>
struct GateWorkspace {
  Index batch = 0;
  MlpWorkspace<S> net;
  Matrix<S> weights;   ///< softmax output (n_experts x max_batch)
  Matrix<S> d_logits;  ///< backward scratch (n_experts x max_batch)
};

template <class S>
GateWorkspace<S> make_workspace(const Gate<S>& g, Index max_batch) {
  GateWorkspace<S> ws;
  ws.net = make_workspace(g.net, max_batch);
  ws.weights = Matrix<S>::Zero(g.n_experts(), max_batch);
  ws.d_logits = Matrix<S>::Zero(g.n_experts(), max_batch);
  return ws;
}

/// Expert weights for x (n_in x B), stored in `ws.weights` (n_experts x B; columns sum to 1).
template <class S>
CMOE_REALTIME auto forward(const Gate<S>& g, GateWorkspace<S>& ws,
                           const ConstMatrixRef<S>& x) noexcept {
  const Index B = x.cols();
  ws.batch = B;
  const auto logits = forward(g.net, ws.net, x);
  softmax<S>(logits, ws.weights.leftCols(B));
  return ws.weights.leftCols(B);
}

/// Back-propagates dL/dw (n_experts x B) through the softmax and the net into `grad`.
template <class S>
void backward(const Gate<S>& g, GateWorkspace<S>& ws, const ConstMatrixRef<S>& d_weights,
              GateGrad<S>& grad) noexcept {
  const Index B = ws.batch;
  softmax_backward<S>(ws.weights.leftCols(B), d_weights, ws.d_logits.leftCols(B));
  backward(g.net, ws.net, ws.d_logits.leftCols(B), grad.net);
}

}  // namespace cmoe
