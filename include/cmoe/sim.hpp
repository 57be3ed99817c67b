// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// sim/: the simulator adapter contract, the G1 leg kinematics, the kinematic harness, the
/// locomotion task layer, the vectorised environment and the paper's runway benchmark.

#include "cmoe/sim/adapter.hpp"
#include "cmoe/sim/adapter_checks.hpp"
#include "cmoe/sim/benchmark.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/leg_kinematics.hpp"
#include "cmoe/sim/locomotion_task.hpp"
#include "cmoe/sim/scripted_gait.hpp"
#include "cmoe/sim/vec_env.hpp"
