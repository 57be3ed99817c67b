// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The task configuration the sim/ tests share: no noise, no randomisation, no action delay, a
// fixed 0.8 m/s forward command (what a test then checks is the task's own behaviour).

#include "cmoe/sim/locomotion_task.hpp"

namespace cmoe::test {

inline TaskConfig quiet_task_config() {
  TaskConfig c;
  c.obs_noise.enabled = false;
  c.height_noise_enabled = false;
  c.randomization.enabled = false;
  c.action_delay_max = 0;
  c.commands.fixed = true;
  c.commands.fixed_vx = 0.8;
  return c;
}

}  // namespace cmoe::test
