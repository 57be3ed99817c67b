// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Library version (`CMOE_VERSION_*` macros live in core/config.hpp).

#include "cmoe/core/config.hpp"

namespace cmoe {

/// The library version as "major.minor.patch".
constexpr const char* version() noexcept {
  return CMOE_VERSION_STRING;
}

}  // namespace cmoe
