// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Named, flat views over a model's tensors (its parameters) and over its gradients.
///
/// Every model type `X` and its gradient `XGrad` define a static member template
///
///     template <class Self, class F> static void visit(Self& self, const std::string& prefix, F&&
///     f);
///
/// that calls `f(name, tensor)` for each tensor, with the name PyTorch's `state_dict` would use
/// ("0.weight", "experts.3.actor.4.bias"). Model and gradient visit in the same order under the
/// same names, so their views line up one to one. The views below serve Adam, gradient clipping,
/// serialisation and parameter counts.
///
/// Shapes follow PyTorch: a matrix member is a rank-2 tensor [rows, cols]; a vector member is a
/// rank-1 tensor [n]. In memory the data stay column-major (Eigen's order); files store them
/// row-major (PyTorch's order), and io/ converts.

#include "cmoe/core/types.hpp"

#include <string>       // string
#include <type_traits>  // conditional_t, is_const_v, remove_const_t
#include <utility>      // move
#include <vector>       // vector

namespace cmoe {

/// A named view of one tensor's storage. `T` is `S` or `const S`.
template <class T>
struct TensorView {
  std::string name;   ///< state_dict key
  T* data = nullptr;  ///< column-major storage (rows x cols)
  Index rows = 0;
  Index cols = 0;
  int rank = 2;  ///< 1 for vectors ([rows]), 2 for matrices ([rows, cols])

  Index size() const noexcept { return rows * cols; }
  /// The tensor as an Eigen matrix (rows x cols) over the same storage.
  Eigen::Map<std::conditional_t<std::is_const_v<T>, const Matrix<std::remove_const_t<T>>,
                                Matrix<std::remove_const_t<T>>>>
  matrix() const noexcept {
    return {data, rows, cols};
  }
  /// The tensor as one flat column (size()) over the same storage.
  Eigen::Map<std::conditional_t<std::is_const_v<T>, const Vector<std::remove_const_t<T>>,
                                Vector<std::remove_const_t<T>>>>
  flat() const noexcept {
    return {data, size()};
  }
};

/// The views of all tensors of one object, in visit order.
template <class T>
using TensorList = std::vector<TensorView<T>>;

/// Calls `f(name, tensor)` for every tensor of `obj` (a model or a gradient), names prefixed.
template <class M, class F>
void visit_tensors(M& obj, const std::string& prefix, F&& f) {
  std::remove_const_t<M>::visit(obj, prefix, f);
}

/// Views of every tensor of `obj`: writable for a non-const object, read-only for a const one.
/// The views point into `obj`; they stay valid while `obj` lives and is not resized or copied
/// over (moving `obj` keeps them valid, copying it does not carry them to the copy).
template <class M>
auto tensors(M& obj, const std::string& prefix = {}) {
  using Scalar = typename std::remove_const_t<M>::Scalar;
  using T = std::conditional_t<std::is_const_v<M>, const Scalar, Scalar>;
  TensorList<T> out;
  visit_tensors(obj, prefix, [&out](std::string name, auto& tensor) {
    TensorView<T> v;
    v.name = std::move(name);
    v.data = tensor.data();
    v.rows = tensor.rows();
    v.cols = tensor.cols();
    v.rank = std::remove_reference_t<decltype(tensor)>::ColsAtCompileTime == 1 ? 1 : 2;
    out.push_back(std::move(v));
  });
  return out;
}

/// Total number of scalars in `obj`'s tensors (the parameter count of a model).
template <class M>
Index parameter_count(const M& obj) {
  Index n = 0;
  visit_tensors(obj, {}, [&n](const std::string&, const auto& tensor) { n += tensor.size(); });
  return n;
}

/// Sets every tensor of `obj` to zero (typically a gradient before a backward pass).
template <class M>
void set_zero(M& obj) {
  visit_tensors(obj, {}, [](const std::string&, auto& tensor) { tensor.setZero(); });
}

/// True when two views describe the same tensors (names, shapes, order): model and gradient.
template <class T, class U>
bool same_layout(const TensorList<T>& a, const TensorList<U>& b) noexcept {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i].name != b[i].name || a[i].rows != b[i].rows || a[i].cols != b[i].cols) return false;
  }
  return true;
}

}  // namespace cmoe
