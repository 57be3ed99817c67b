// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Umbrella header: every area of cmoe.

#include "cmoe/analysis.hpp"
#include "cmoe/contrastive.hpp"
#include "cmoe/core.hpp"
#include "cmoe/deploy.hpp"
#include "cmoe/estimators.hpp"
#include "cmoe/io.hpp"
#include "cmoe/moe.hpp"
#include "cmoe/nn.hpp"
#include "cmoe/policy.hpp"
#include "cmoe/rl.hpp"
#include "cmoe/reward.hpp"
#include "cmoe/robot.hpp"
#include "cmoe/sim.hpp"
#include "cmoe/terrain.hpp"
#include "cmoe/version.hpp"
