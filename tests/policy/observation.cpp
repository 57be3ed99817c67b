// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/policy/observation.hpp"

#include <doctest/doctest.h>

using namespace cmoe;

TEST_CASE("the official observation layout (humanoid.py / g1_cmoe_config.py)") {
  const ObservationLayout L = make_observation_layout();
  CHECK(L.frame_size == 45);
  CHECK(frame_size_of(L.config) == 45);
  CHECK(L.command_size == 3);
  CHECK(L.history_size == 450);
  CHECK(L.n_heights == 77);
  CHECK(L.heights_offset == 450);
  CHECK(L.actor_size == 527);
  CHECK(L.critic_size == 128);
  CHECK(L.critic_velocity_offset == 45);
  CHECK(L.critic_heights_offset == 51);
  CHECK(L.next_target_offset == 3);
  CHECK(L.next_target_size == 45);
  // frame order: command (3), ang_vel (3), gravity (3), q - q0 (12), qdot (12), last action (12)
  CHECK(ObservationLayout::offset_of(L.frame, "base_ang_vel") == 3);
  CHECK(ObservationLayout::offset_of(L.frame, "projected_gravity") == 6);
  CHECK(ObservationLayout::offset_of(L.frame, "dof_pos") == 9);
  CHECK(ObservationLayout::offset_of(L.frame, "dof_vel") == 21);
  CHECK(ObservationLayout::offset_of(L.frame, "last_action") == 33);
  CHECK(ObservationLayout::offset_of(L.frame, "gait_phase") == -1);
  const Vector<double> s = frame_scales(L);
  CHECK(s(0) == 2.0);
  CHECK(s(1) == 2.0);
  CHECK(s(2) == 0.25);
  CHECK(s(3) == 0.25);
  CHECK(s(21) == 0.05);
  CHECK(s(44) == 1.0);
  const auto pi = policy_input_terms(L, 3, 16, 16);
  CHECK(terms_size(pi) == 157);
  CHECK(pi[3].name == "heights");
  CHECK(pi[3].offset == 64);
  CHECK(terms_size(policy_input_terms(L, 3, 16, 0)) == 141);
}

TEST_CASE("layouts follow the configured sizes") {
  ObservationConfig c;
  c.n_actions = 2;
  c.history = 3;
  c.height_rows = 3;
  c.height_cols = 2;
  c.critic_disturbance = false;
  const ObservationLayout L = make_observation_layout(c);
  CHECK(L.frame_size == frame_size_of(c));
  CHECK(L.frame_size == 15);
  CHECK(L.actor_size == 45 + 6);
  CHECK(L.critic_size == 15 + 3 + 6);
  CHECK(L.next_target_size == 15);
  c.n_actions = 0;
  CHECK_FALSE(validate(c).ok());
}
