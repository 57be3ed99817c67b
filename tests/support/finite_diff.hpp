// SPDX-License-Identifier: BSD-3-Clause
#pragma once

// Central finite differences in double, the reference for every backward pass:
//
//     dL/dp_k ~ (L(p + h e_k) - L(p - h e_k)) / (2 h)
//
// The truncation error is O(h^2) and the rounding error O(eps / h); h = 1e-6 puts both near
// 1e-10 relative for the smooth losses used here.

#include "cmoe/core/types.hpp"

#include <functional>

namespace cmoe::test {

/// Numerical gradient of the scalar `loss()` with respect to the `n` doubles at `data`,
/// perturbing each in place and restoring it.
inline Vector<double> numeric_gradient(const std::function<double()>& loss, double* data, Index n,
                                       double h = 1e-6) {
  Vector<double> g(n);
  for (Index k = 0; k < n; ++k) {
    const double saved = data[k];
    data[k] = saved + h;
    const double up = loss();
    data[k] = saved - h;
    const double down = loss();
    data[k] = saved;
    g(k) = (up - down) / (2.0 * h);
  }
  return g;
}

/// Same, for an Eigen matrix or vector (result has its shape).
template <class M>
Matrix<double> numeric_gradient(const std::function<double()>& loss, M& m, double h = 1e-6) {
  Vector<double> g = numeric_gradient(loss, m.data(), m.size(), h);
  return Eigen::Map<Matrix<double>>(g.data(), m.rows(), m.cols());
}

}  // namespace cmoe::test
