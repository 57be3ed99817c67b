// SPDX-License-Identifier: BSD-3-Clause
#pragma once

// Tensor comparison used by every test.
//
// rel_error(a, b) = max_i |a_i - b_i| / max(max_i |b_i|, floor): the largest deviation measured
// against the reference tensor's scale. "Within 1e-5 relative" in the tests means
// rel_error(cmoe, reference) <= 1e-5. Element-wise relative error is not used because
// reference values near zero (an ELU output at z = -1e-6, a gradient that cancels) would make it
// meaningless.

#include "cmoe/core/types.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cmoe::test {

template <class A, class B>
double rel_error(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b,
                 double floor = 1e-30) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return std::numeric_limits<double>::infinity();
  if (a.size() == 0) return 0.0;
  const auto ad = a.template cast<double>().eval();
  const auto bd = b.template cast<double>().eval();
  if (!ad.allFinite() || !bd.allFinite()) return std::numeric_limits<double>::infinity();
  const double scale = std::max(bd.cwiseAbs().maxCoeff(), floor);
  return (ad - bd).cwiseAbs().maxCoeff() / scale;
}

}  // namespace cmoe::test
