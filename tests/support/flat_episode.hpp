// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// An episode of the quiet task (quiet_task.hpp) on a fresh flat harness, started at (1, 1.5)
// facing +x with its random stream seeded 4: the start the sim/ tests of the gaits and their
// experts share.

#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/locomotion_task.hpp"
#include "quiet_task.hpp"

#include <doctest/doctest.h>

namespace cmoe::test {

struct FlatEpisode {
  KinematicHarness sim;
  LocomotionTask<KinematicHarness> task{quiet_task_config(), g1_description()};
  Rng rng{4};
  FlatEpisode() {
    REQUIRE(task.bind(sim).ok());
    EpisodeSpec sp;
    sp.x = 1.0;
    sp.y = 1.5;
    task.reset(sim, sp, rng);
  }
};

}  // namespace cmoe::test
