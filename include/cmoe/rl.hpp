// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// rl/: rollout storage, GAE, PPO losses, the CMoE update, the environment interface, the
/// ContextReach task and the on-policy runner.

#include "cmoe/rl/cmoe_ppo.hpp"
#include "cmoe/rl/context_reach.hpp"
#include "cmoe/rl/env.hpp"
#include "cmoe/rl/gae.hpp"
#include "cmoe/rl/ppo.hpp"
#include "cmoe/rl/rollout_storage.hpp"
#include "cmoe/rl/runner.hpp"
