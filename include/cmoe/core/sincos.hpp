// SPDX-License-Identifier: BSD-3-Clause
// Sines and cosines of a few angles at once, in SIMD registers.
//
// The kinematic harness needs sin and cos of its twelve joint angles at every physics step; one
// libm call per angle was a tenth of the vectorised environment's time. `sincos_block` takes a
// block of angles: range reduction by pi / 2 in three parts (Cody-Waite), then the minimax
// polynomials of the classic fdlibm kernels on [-pi / 4, pi / 4], all on Eigen packets. Within
// |x| <= 2^20 the results are within 2 ulp of the exact value (1.43 measured) (the tests compare with long
// double over [-1000, 1000] and next to the multiples of pi / 4); larger, infinite or NaN
// angles go through std::sin / std::cos.
#pragma once

#include "cmoe/core/types.hpp"

#include <cmath>  // sin, cos, abs

namespace cmoe {
namespace detail {

/// s[i] = sin(x[i]), c[i] = cos(x[i]) for i < n, n <= N (N a multiple of 4: the angles of
/// one block are evaluated side by side, N / 8 AVX-512 or N / 4 AVX2 registers at a time).
template <int N = 8>
inline void sincos_block(const double* x, int n, double* s, double* c) noexcept {
  static_assert(N >= 4 && N <= 32 && N % 4 == 0, "sincos_block: N");
  using A = Eigen::Array<double, N, 1>;
  A v = A::Zero();
  bool slow = false;
  for (int i = 0; i < n; ++i) {
    v(i) = x[i];
    slow |= !(std::abs(x[i]) <= 1048576.0);  // also NaN
  }
  if (slow) {
    for (int i = 0; i < n; ++i) s[i] = std::sin(x[i]), c[i] = std::cos(x[i]);
    return;
  }
  // k = round(x 2 / pi); r = x - k pi / 2 with pi / 2 in three 33-bit parts and a tail, each
  // product k p exact (|k| < 2^20): accurate to the last bit of r even next to a multiple of
  // pi / 2, where r is small and the subtraction cancels (fdlibm's medium-size reduction)
  constexpr double two_over_pi = 6.36619772367581382433e-01;
  constexpr double p1 = 1.57079632673412561417e+00, p2 = 6.07710050630396597660e-11;
  constexpr double p3 = 2.02226624871116645580e-21, p3t = 8.47842766036889956997e-32;
  const A k = (v * two_over_pi + 0.5).floor();
  const A r1 = v - k * p1;
  const A r2 = r1 - k * p2;
  const A w2 = k * p2;
  const A e2 = (r1 - r2) - w2;  // what the subtraction of k p2 lost
  const A w3 = k * p3;
  const A r3 = r2 - w3;
  const A tail = k * p3t - (((r2 - r3) - w3) + e2);
  const A r = r3 - tail;
  const A z = r * r;
  // sin(r) = r + r^3 (S1 + z S2 + ... + z^5 S6)
  const A ps = -1.66666666666666324348e-01 +
               z * (8.33333333332248946124e-03 +
                    z * (-1.98412698298579493134e-04 +
                         z * (2.75573137070700676789e-06 + z * (-2.50507602534068634195e-08 + z * 1.58969099521155010221e-10))));
  const A sr = r + (r * z) * ps;
  // cos(r) = 1 - z / 2 + z^2 (C1 + ... + z^5 C6), summed so that 1 - z / 2 keeps its low bits
  const A pc = 4.16666666666666019037e-02 +
               z * (-1.38888888888741095749e-03 +
                    z * (2.48015872894767294178e-05 +
                         z * (-2.75573143513906633035e-07 + z * (2.08757232129817482790e-09 + z * -1.13596475577881948265e-11))));
  const A hz = 0.5 * z, w = 1.0 - hz;
  const A cr = w + (((1.0 - w) - hz) + (z * z) * pc);
  // quadrant q = k mod 4: (sin, cos) = (s, c), (c, -s), (-s, -c), (-c, s)
  const A q = k - 4.0 * (0.25 * k).floor();
  const auto odd = (q == 1.0) || (q == 3.0);
  const A so = odd.select(cr, sr), co = odd.select(sr, cr);
  const A sv = (v == 0.0).select(v, (q >= 2.0).select(-so, so));  // sin(-0) = -0
  const A cv = ((q == 1.0) || (q == 2.0)).select(-co, co);
  for (int i = 0; i < n; ++i) s[i] = sv(i), c[i] = cv(i);
}

}  // namespace detail
}  // namespace cmoe
