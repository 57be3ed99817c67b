// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Scalar-templated Eigen aliases used across the library.
///
/// Batches are columns: an input of `n` features for `B` samples is a `Matrix<S>` of shape
/// (n x B), column-major, so one sample is one contiguous column and batch 1 is a GEMV.
/// Weights use PyTorch's layout `W (n_out x n_in)`, `y = W x + b`.

// GCC 12 reports false "(may be) used uninitialized" warnings inside its own AVX-512 intrinsics
// when Eigen's packet code is inlined (GCC bug 105593, fixed in GCC 13); the locations are in
// the intrinsic headers, which this keeps quiet without touching the warning elsewhere.
// CMOE_EIGEN_INCLUDE_BEGIN / _END bracket any Eigen include (other modules use them too).
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ < 13
#define CMOE_EIGEN_INCLUDE_BEGIN                                  \
  _Pragma("GCC diagnostic push")                                  \
  _Pragma("GCC diagnostic ignored \"-Wmaybe-uninitialized\"")     \
  _Pragma("GCC diagnostic ignored \"-Wuninitialized\"")
#define CMOE_EIGEN_INCLUDE_END _Pragma("GCC diagnostic pop")
#else
#define CMOE_EIGEN_INCLUDE_BEGIN
#define CMOE_EIGEN_INCLUDE_END
#endif
CMOE_EIGEN_INCLUDE_BEGIN
#include <Eigen/Core>
CMOE_EIGEN_INCLUDE_END

namespace cmoe {

using Index = Eigen::Index;

/// Dense column-major matrix with run-time sizes.
template <class S>
using Matrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
/// Dense column vector with run-time size.
template <class S>
using Vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;
/// Dense row vector with run-time size.
template <class S>
using RowVector = Eigen::Matrix<S, 1, Eigen::Dynamic>;

namespace detail {
// Nested typedefs make the Ref aliases below non-deduced in function templates, so that
// `forward(const Linear<S>&, const ConstMatrixRef<S>&)` deduces S from the model alone and
// accepts any compatible Eigen expression for the matrix argument.
template <class S>
struct RefTypes {
  using MatrixRef = Eigen::Ref<Matrix<S>>;
  using ConstMatrixRef = Eigen::Ref<const Matrix<S>>;
  using VectorRef = Eigen::Ref<Vector<S>>;
  using ConstVectorRef = Eigen::Ref<const Vector<S>>;
};
}  // namespace detail

/// Writable view of a matrix or of a column block of one (no copy for contiguous columns).
/// Pass by value.
template <class S>
using MatrixRef = typename detail::RefTypes<S>::MatrixRef;
/// Read-only view of a matrix, vector or column block. Pass by const reference.
template <class S>
using ConstMatrixRef = typename detail::RefTypes<S>::ConstMatrixRef;
/// Writable view of a contiguous vector. Pass by value.
template <class S>
using VectorRef = typename detail::RefTypes<S>::VectorRef;
/// Read-only view of a contiguous vector. Pass by const reference.
template <class S>
using ConstVectorRef = typename detail::RefTypes<S>::ConstVectorRef;

}  // namespace cmoe
