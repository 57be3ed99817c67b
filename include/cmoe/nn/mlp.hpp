// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Multi-layer perceptron: a stack of `Linear` layers with an activation between them, as the
/// `nn.Sequential(Linear, act, Linear, act, ..., Linear)` of the authors' code. By default no
/// activation follows the last layer; `output` sets one (the estimators' encoders end in ELU).
///
/// Layer k is named "<2k>." in the state_dict, because the Sequential interleaves activation
/// modules: an actor [157, 512, 256, 128, 12] has tensors 0.*, 2.*, 4.*, 6.*.
///
/// Model / Workspace / Grad:
///   - `Mlp<S>` holds parameters only and is shared read-only between threads;
///   - `MlpWorkspace<S>` is sized once for a maximum batch and holds the activations the
///     backward pass needs; `forward` writes there and never allocates at batch 1;
///   - `MlpGrad<S>` is shaped like the model; `backward` accumulates into it.

#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/nn/activation.hpp"
#include "cmoe/nn/linear.hpp"

#include <algorithm>    // max
#include <string>       // string, to_string
#include <type_traits>  // decay_t
#include <utility>      // move
#include <vector>       // vector

namespace cmoe {

/// Checks a layer-size list: at least two sizes, each in [1, max_size].
inline Status validate_mlp_dims(const std::vector<Index>& dims, Index max_size = Index(1) << 24) {
  if (dims.size() < 2)
    return make_error(ErrorCode::InvalidArgument, {}, "at least 2 layer sizes",
                      std::to_string(dims.size()), "Mlp dims");
  for (std::size_t i = 0; i < dims.size(); ++i) {
    if (dims[i] < 1 || dims[i] > max_size)
      return make_error(ErrorCode::OutOfRange, "/" + std::to_string(i),
                        "a layer size in [1, " + std::to_string(max_size) + "]",
                        std::to_string(dims[i]), "Mlp dims");
  }
  return {};
}

/// Parameters of a multi-layer perceptron.
template <class S>
struct Mlp {
  using Scalar = S;

  std::vector<Linear<S>> layers;             ///< layers[k]: dims[k] -> dims[k+1]
  Activation hidden = Activation::ELU;       ///< after every layer but the last
  Activation output = Activation::Identity;  ///< after the last layer

  Mlp() = default;
  /// Zero-initialised layers of sizes dims[0] -> dims[1] -> ... (see `validate_mlp_dims`).
  Mlp(const std::vector<Index>& dims, Activation hidden_act,
      Activation output_act = Activation::Identity)
      : hidden(hidden_act), output(output_act) {
    CMOE_ASSERT(validate_mlp_dims(dims).ok(), "Mlp: invalid dims");
    for (std::size_t k = 0; k + 1 < dims.size(); ++k) layers.emplace_back(dims[k], dims[k + 1]);
  }

  Index n_in() const noexcept { return layers.empty() ? 0 : layers.front().n_in(); }
  Index n_out() const noexcept { return layers.empty() ? 0 : layers.back().n_out(); }
  Index n_layers() const noexcept { return static_cast<Index>(layers.size()); }
  /// The activation after layer k.
  Activation activation(Index k) const noexcept { return k + 1 == n_layers() ? output : hidden; }
  /// Layer sizes [n_in, ..., n_out].
  std::vector<Index> dims() const {
    std::vector<Index> d;
    if (layers.empty()) return d;
    d.push_back(n_in());
    for (const auto& l : layers) d.push_back(l.n_out());
    return d;
  }
  /// Widest layer input or output.
  Index max_width() const noexcept {
    Index w = n_in();
    for (const auto& l : layers) w = std::max(w, l.n_out());
    return w;
  }

  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    for (std::size_t k = 0; k < self.layers.size(); ++k)
      std::decay_t<decltype(self.layers[k])>::visit(self.layers[k],
                                                    prefix + std::to_string(2 * k) + ".", f);
  }

  template <class T>
  Mlp<T> cast() const {
    Mlp<T> out;
    out.hidden = hidden;
    out.output = output;
    for (const auto& l : layers) out.layers.push_back(l.template cast<T>());
    return out;
  }
};

/// An Mlp with PyTorch's default initialisation of every layer.
template <class S>
Mlp<S> make_mlp(const std::vector<Index>& dims, Activation hidden, Rng& rng,
                Activation output = Activation::Identity) {
  Mlp<S> m(dims, hidden, output);
  for (auto& l : m.layers) init_default(l, rng);
  return m;
}

/// Gradient of an `Mlp`, shaped like it.
template <class S>
struct MlpGrad {
  using Scalar = S;
  std::vector<LinearGrad<S>> layers;

  MlpGrad() = default;
  explicit MlpGrad(const Mlp<S>& m) {
    for (const auto& l : m.layers) layers.emplace_back(l);
  }

  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    for (std::size_t k = 0; k < self.layers.size(); ++k)
      std::decay_t<decltype(self.layers[k])>::visit(self.layers[k],
                                                    prefix + std::to_string(2 * k) + ".", f);
  }
};

template <class S>
MlpGrad<S> make_grad(const Mlp<S>& m) {
  return MlpGrad<S>(m);
}

/// Scratch and saved activations for one Mlp, sized for at most `max_batch` columns.
template <class S>
struct MlpWorkspace {
  Index max_batch = 0;  ///< columns every buffer holds
  Index batch = 0;      ///< columns of the last forward
  /// act[0]: the input (n_in x max_batch); act[k+1]: output of layer k after its activation
  /// (dims[k+1] x max_batch). act.back() is the network output.
  std::vector<Matrix<S>> act;
  Matrix<S> delta;       ///< backward scratch (max_width x max_batch)
  Matrix<S> delta_prev;  ///< backward scratch (max_width x max_batch)
};

/// Allocates the workspace of `m` for batches of up to `max_batch` columns.
template <class S>
MlpWorkspace<S> make_workspace(const Mlp<S>& m, Index max_batch) {
  CMOE_ASSERT(max_batch >= 1, "make_workspace: max_batch must be >= 1");
  MlpWorkspace<S> ws;
  ws.max_batch = max_batch;
  ws.act.emplace_back(Matrix<S>::Zero(m.n_in(), max_batch));
  for (const auto& l : m.layers) ws.act.emplace_back(Matrix<S>::Zero(l.n_out(), max_batch));
  ws.delta = Matrix<S>::Zero(m.max_width(), max_batch);
  ws.delta_prev = Matrix<S>::Zero(m.max_width(), max_batch);
  return ws;
}

/// True when `ws` was made for a model of `m`'s shape.
template <class S>
bool check_workspace(const Mlp<S>& m, const MlpWorkspace<S>& ws) noexcept {
  if (ws.max_batch < 1 || ws.act.size() != m.layers.size() + 1) return false;
  if (ws.act[0].rows() != m.n_in() || ws.act[0].cols() != ws.max_batch) return false;
  for (std::size_t k = 0; k < m.layers.size(); ++k)
    if (ws.act[k + 1].rows() != m.layers[k].n_out() || ws.act[k + 1].cols() != ws.max_batch)
      return false;
  return ws.delta.rows() >= m.max_width() && ws.delta.cols() == ws.max_batch &&
         ws.delta_prev.rows() >= m.max_width() && ws.delta_prev.cols() == ws.max_batch;
}

/// The output of the last forward (n_out x batch), stored in `ws.act.back()`.
template <class S>
auto output(const MlpWorkspace<S>& ws) noexcept {
  return ws.act.back().leftCols(ws.batch);
}

/// Runs the network on X (n_in x B, B <= ws.max_batch). The input is copied into `ws.act[0]`,
/// every layer's output is kept for `backward`, and the result is stored in `ws.act.back()`
/// (returned as a view, n_out x B). Allocation-free at batch 1.
template <class S>
CMOE_REALTIME auto forward(const Mlp<S>& m, MlpWorkspace<S>& ws,
                           const ConstMatrixRef<S>& x) noexcept {
  CMOE_ASSERT(x.rows() == m.n_in(), "Mlp forward: x has the wrong number of rows");
  CMOE_ASSERT(x.cols() >= 1 && x.cols() <= ws.max_batch, "Mlp forward: batch exceeds workspace");
  const Index B = x.cols();
  ws.batch = B;
  ws.act[0].leftCols(B) = x;
  for (Index k = 0; k < m.n_layers(); ++k) {
    const Linear<S>& layer = m.layers[static_cast<std::size_t>(k)];
    auto in = ws.act[static_cast<std::size_t>(k)].leftCols(B);
    auto out = ws.act[static_cast<std::size_t>(k + 1)].leftCols(B);
    if (B == 1) {
      // compile-time vector shapes: Eigen's GEMV kernel, no blocking buffers
      out.col(0).noalias() = layer.W * in.col(0);
      out.col(0) += layer.b;
    } else {
      out.noalias() = layer.W * in;
      out.colwise() += layer.b;
    }
    activate(m.activation(k), out);
  }
  return output(ws);
}

namespace detail {

// Implementation of both `backward` overloads (dx may be null).
template <class S>
void mlp_backward(const Mlp<S>& m, MlpWorkspace<S>& ws, const ConstMatrixRef<S>& dy, MlpGrad<S>& g,
                  MatrixRef<S>* dx) noexcept {
  const Index B = ws.batch;
  const Index L = m.n_layers();
  CMOE_ASSERT(dy.rows() == m.n_out() && dy.cols() == B, "Mlp backward: dy shape");
  CMOE_ASSERT(g.layers.size() == m.layers.size(), "Mlp backward: grad does not match model");
  CMOE_ASSERT(dx == nullptr || (dx->rows() == m.n_in() && dx->cols() == B),
              "Mlp backward: dx shape");
  // delta holds dloss/d(pre-activation) of layer k, delta_prev receives the next one down.
  {
    const auto& y = ws.act[static_cast<std::size_t>(L)];
    activation_backward(m.activation(L - 1), y.leftCols(B), dy,
                        ws.delta.topLeftCorner(m.n_out(), B));
  }
  for (Index k = L - 1; k >= 0; --k) {
    const auto ku = static_cast<std::size_t>(k);
    const Linear<S>& layer = m.layers[ku];
    const auto delta = ws.delta.topLeftCorner(layer.n_out(), B);
    const auto in = ws.act[ku].leftCols(B);
    g.layers[ku].dW.noalias() += delta * in.transpose();
    g.layers[ku].db += delta.rowwise().sum();
    if (k > 0) {
      auto prev = ws.delta_prev.topLeftCorner(layer.n_in(), B);
      prev.noalias() = layer.W.transpose() * delta;
      activation_backward(m.activation(k - 1), in, prev, prev);
      ws.delta.swap(ws.delta_prev);
    } else if (dx != nullptr) {
      dx->noalias() = layer.W.transpose() * delta;
    }
  }
}

}  // namespace detail

/// Back-propagates dY (n_out x B, the batch of the last forward) and accumulates every layer's
/// gradient into `g`.
template <class S>
void backward(const Mlp<S>& m, MlpWorkspace<S>& ws, const ConstMatrixRef<S>& dy,
              MlpGrad<S>& g) noexcept {
  detail::mlp_backward(m, ws, dy, g, nullptr);
}

/// As above, and writes dX (n_in x B), the gradient with respect to the input.
template <class S>
void backward(const Mlp<S>& m, MlpWorkspace<S>& ws, const ConstMatrixRef<S>& dy, MlpGrad<S>& g,
              MatrixRef<S> dx) noexcept {
  detail::mlp_backward(m, ws, dy, g, &dx);
}

}  // namespace cmoe
