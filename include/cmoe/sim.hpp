// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// sim/: the simulator adapter contract, the G1 leg kinematics, the kinematic harness, the
/// locomotion task layer, the vectorised environment, the paper's runway benchmark, the scripted
/// gait and its imitation expert, and the G1 leg model as MJCF (the MuJoCo adapter itself,
/// sim/mujoco_adapter.hpp, needs MuJoCo's headers and is included on its own).

#include "cmoe/sim/adapter.hpp"
#include "cmoe/sim/adapter_checks.hpp"
#include "cmoe/sim/benchmark.hpp"
#include "cmoe/sim/benchmark_report.hpp"
#include "cmoe/sim/gait_expert.hpp"
#include "cmoe/sim/reactive_gait.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/leg_kinematics.hpp"
#include "cmoe/sim/locomotion_task.hpp"
#include "cmoe/sim/mujoco_model.hpp"
#include "cmoe/sim/scripted_gait.hpp"
#include "cmoe/sim/vec_env.hpp"
