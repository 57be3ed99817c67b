// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// reward/: the paper's 20 reward terms and the weighted reward set.

#include "cmoe/reward/reward_set.hpp"
#include "cmoe/reward/terms.hpp"
