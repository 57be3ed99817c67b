// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Angles: pi, and an angle brought back into [-pi, pi].

#include <cmath>  // remainder

namespace cmoe {

inline constexpr double kPi = 3.14159265358979323846;

/// `a` less the nearest multiple of 2 pi: in [-pi, pi] (exactly, IEEE remainder, no rounding
/// error); NaN and infinities give NaN. The difference of two headings, as the turn between them.
inline double wrap_to_pi(double a) noexcept { return std::remainder(a, 2.0 * kPi); }

}  // namespace cmoe
