// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Fully connected layer, `y = W x + b`, in PyTorch's layout (`nn.Linear`: W is n_out x n_in).
///
/// For a batch X (n_in x B): Y = W X + b 1^T. Backward, for an upstream gradient dY (n_out x B):
///
///     dW += dY X^T        db += dY 1        dX = W^T dY

#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/types.hpp"

#include <cmath>   // sqrt
#include <string>  // string

namespace cmoe {

/// Parameters of a fully connected layer.
template <class S>
struct Linear {
  using Scalar = S;

  Matrix<S> W;  ///< weights (n_out x n_in)
  Vector<S> b;  ///< bias (n_out)

  Linear() = default;
  /// A zero-initialised layer.
  Linear(Index n_in, Index n_out) : W(Matrix<S>::Zero(n_out, n_in)), b(Vector<S>::Zero(n_out)) {}

  Index n_in() const noexcept { return W.cols(); }
  Index n_out() const noexcept { return W.rows(); }

  /// state_dict names: "<prefix>weight", "<prefix>bias".
  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    f(prefix + "weight", self.W);
    f(prefix + "bias", self.b);
  }

  /// The same layer in another scalar type.
  template <class T>
  Linear<T> cast() const {
    Linear<T> out;
    out.W = W.template cast<T>();
    out.b = b.template cast<T>();
    return out;
  }
};

/// Gradient of a `Linear`, shaped like it.
template <class S>
struct LinearGrad {
  using Scalar = S;

  Matrix<S> dW;  ///< dloss/dW (n_out x n_in)
  Vector<S> db;  ///< dloss/db (n_out)

  LinearGrad() = default;
  explicit LinearGrad(const Linear<S>& m)
      : dW(Matrix<S>::Zero(m.n_out(), m.n_in())), db(Vector<S>::Zero(m.n_out())) {}

  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    f(prefix + "weight", self.dW);
    f(prefix + "bias", self.db);
  }
};

/// A zero gradient for `m`.
template <class S>
LinearGrad<S> make_grad(const Linear<S>& m) {
  return LinearGrad<S>(m);
}

/// PyTorch's default `nn.Linear` initialisation: W and b each drawn from U(-k, k),
/// k = 1/sqrt(n_in) (kaiming_uniform with a = sqrt(5) reduces to this bound).
template <class S>
void init_default(Linear<S>& m, Rng& rng) noexcept {
  const double k = m.n_in() > 0 ? 1.0 / std::sqrt(static_cast<double>(m.n_in())) : 0.0;
  fill_uniform(rng, m.W, -k, k);
  fill_uniform(rng, m.b, -k, k);
}

/// Y = W X + b for a batch X (n_in x B); writes Y (n_out x B). Y must not alias X.
/// Batch 1 (one column) takes the GEMV path and does not allocate.
template <class S>
CMOE_REALTIME void forward(const Linear<S>& m, const ConstMatrixRef<S>& x,
                           MatrixRef<S> y) noexcept {
  CMOE_ASSERT(x.rows() == m.n_in(), "Linear forward: x has the wrong number of rows");
  CMOE_ASSERT(y.rows() == m.n_out() && y.cols() == x.cols(), "Linear forward: y shape");
  if (x.cols() == 1) {
    y.col(0).noalias() = m.W * x.col(0);
    y.col(0) += m.b;
  } else {
    y.noalias() = m.W * x;
    y.colwise() += m.b;
  }
}

/// Accumulates dW += dY X^T and db += dY 1 into `g`, for the batch X that produced the output.
template <class S>
void backward(const Linear<S>& m, const ConstMatrixRef<S>& x, const ConstMatrixRef<S>& dy,
              LinearGrad<S>& g) noexcept {
  CMOE_ASSERT(x.rows() == m.n_in() && dy.rows() == m.n_out() && dy.cols() == x.cols(),
              "Linear backward: shapes");
  CMOE_ASSERT(g.dW.rows() == m.n_out() && g.dW.cols() == m.n_in(), "Linear backward: grad");
  g.dW.noalias() += dy * x.transpose();
  g.db += dy.rowwise().sum();
}

/// As above, and writes dX = W^T dY (n_in x B).
template <class S>
void backward(const Linear<S>& m, const ConstMatrixRef<S>& x, const ConstMatrixRef<S>& dy,
              LinearGrad<S>& g, MatrixRef<S> dx) noexcept {
  backward(m, x, dy, g);
  CMOE_ASSERT(dx.rows() == m.n_in() && dx.cols() == dy.cols(), "Linear backward: dx shape");
  dx.noalias() = m.W.transpose() * dy;
}

}  // namespace cmoe
