// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// core/: angles, configuration macros, Eigen aliases, Status/Result errors and the seeded Rng.

#include "cmoe/core/angle.hpp"
#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/sincos.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
