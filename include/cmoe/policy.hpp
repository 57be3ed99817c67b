// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// policy/: the observation layout and the CMoE / Vanilla MoE / Base actor-critics.

#include "cmoe/policy/actor_critic.hpp"
#include "cmoe/policy/observation.hpp"
