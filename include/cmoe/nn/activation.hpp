// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Element-wise activations and their derivatives.
///
///     identity  y = z
///     relu      y = max(z, 0)
///     elu       y = z if z > 0 else exp(z) - 1      (alpha = 1, as PyTorch computes it)
///     tanh      y = tanh(z)
///
/// Every derivative here is a function of the output y alone (elu: 1 if y > 0 else y + 1;
/// relu: 1 if y > 0 else 0; tanh: 1 - y^2), so a network only keeps its post-activations for
/// the backward pass. This is also how PyTorch's ELU and ReLU backward are defined in terms of
/// their result.

#include "cmoe/core/config.hpp"
#include "cmoe/core/types.hpp"

#include <cstring>  // strcmp

namespace cmoe {

/// The activations a layer may use.
enum class Activation { Identity, ReLU, ELU, Tanh };

/// Name used in model files: "identity", "relu", "elu", "tanh".
inline const char* to_string(Activation a) noexcept {
  switch (a) {
    case Activation::Identity: return "identity";
    case Activation::ReLU: return "relu";
    case Activation::ELU: return "elu";
    case Activation::Tanh: return "tanh";
  }
  return "identity";
}

/// Parses a name written by `to_string(Activation)`; false if unknown.
inline bool activation_from_string(const char* name, Activation& out) noexcept {
  for (Activation a : {Activation::Identity, Activation::ReLU, Activation::ELU, Activation::Tanh}) {
    if (std::strcmp(name, to_string(a)) == 0) {
      out = a;
      return true;
    }
  }
  return false;
}

/// Applies `a` in place to every coefficient of `z` (a matrix, vector or block).
template <class Derived>
CMOE_REALTIME void activate(Activation a, Eigen::MatrixBase<Derived>& z) noexcept {
  using S = typename Derived::Scalar;
  auto arr = z.array();
  switch (a) {
    case Activation::Identity: break;
    case Activation::ReLU: arr = arr.max(S(0)); break;
    // max(z, 0) + (exp(min(z, 0)) - 1) equals the branch form exactly (for z > 0 it adds
    // exp(0) - 1 = 0) and vectorises, where Eigen 3.4's select() runs a scalar exp per element.
    // Eigen's max/min return their left operand when it is NaN (as std::max does), so NaN
    // propagates.
    case Activation::ELU:
      arr = arr.max(S(0)) +
            (arr.min(S(0)).exp() - S(1));
      break;
    case Activation::Tanh: arr = arr.tanh(); break;
  }
}

/// Applies `a` in place to `z` (overload for temporaries such as blocks).
template <class Derived>
CMOE_REALTIME void activate(Activation a, Eigen::MatrixBase<Derived>&& z) noexcept {
  activate(a, z);
}

/// Back-propagates through the activation: `dz = dy * a'(y)` element-wise, where `y` is the
/// activation's output. `dz` may be the same storage as `dy`.
template <class DerivedY, class DerivedDy, class DerivedDz>
CMOE_REALTIME void activation_backward(Activation a, const Eigen::MatrixBase<DerivedY>& y,
                                       const Eigen::MatrixBase<DerivedDy>& dy,
                                       Eigen::MatrixBase<DerivedDz>& dz) noexcept {
  using S = typename DerivedY::Scalar;
  CMOE_ASSERT(y.rows() == dy.rows() && y.cols() == dy.cols(), "activation_backward: dy shape");
  CMOE_ASSERT(y.rows() == dz.rows() && y.cols() == dz.cols(), "activation_backward: dz shape");
  const auto ya = y.array();
  const auto dya = dy.array();
  auto dza = dz.array();
  switch (a) {
    case Activation::Identity: dza = dya; break;
    case Activation::ReLU: dza = (ya > S(0)).select(dya, S(0)); break;
    // a'(y) = 1 for y > 0, y + 1 otherwise: min(y, 0) + 1 in both cases, vectorised
    case Activation::ELU: dza = dya * (ya.min(S(0)) + S(1)); break;
    case Activation::Tanh: dza = dya * (S(1) - ya.square()); break;
  }
}

/// Overload for temporaries such as blocks.
template <class DerivedY, class DerivedDy, class DerivedDz>
CMOE_REALTIME void activation_backward(Activation a, const Eigen::MatrixBase<DerivedY>& y,
                                       const Eigen::MatrixBase<DerivedDy>& dy,
                                       Eigen::MatrixBase<DerivedDz>&& dz) noexcept {
  activation_backward(a, y, dy, dz);
}

}  // namespace cmoe
