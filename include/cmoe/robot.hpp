// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// robot/: the robot description (the G1's 12 leg joints), joint remapping by name, the robot
/// state in stated frames.

#include "cmoe/robot/description.hpp"
#include "cmoe/robot/robot_state.hpp"
