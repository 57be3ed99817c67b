// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The observation layout of CMoE as one table, from which packing, model-file metadata and
/// tests are derived. Defaults are the authors' (humanoid.py, g1_cmoe_config.py):
///
///   frame o_t (45), in this order, each term scaled:
///     command_lin_vel   2   x 2.0        command_yaw_rate  1   x 0.25
///     base_ang_vel      3   x 0.25       projected_gravity 3   x 1
///     dof_pos (q - q0) 12   x 1          dof_vel          12   x 0.05
///     last_action      12   x 1 (raw network output)
///   actor observation (527): 10 frames newest first (history, 450), then the 77 heights
///     (11 x 7 grid, x outer: index = ix * 7 + iy), scaled x 5
///   critic observation (128): frame (45), base_lin_vel x 2 (3), disturbance force (3, N), heights
///     (77)
///   policy input (157): [o_t (45), v̂ (3), z_H (16), heights (77), z_E (16)]; Vanilla MoE drops z_E
///
/// The state estimator's targets are slices of the critic observation: the velocity is
/// critic[45:48] (lin_vel x 2) and the next-frame target is next_critic[3:48], the frame without
/// the command followed by the scaled velocity (the authors' slice).

#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"

#include <string>   // string
#include <utility>  // move
#include <vector>   // vector

namespace cmoe {

/// One named block of an observation vector.
struct ObsTerm {
  std::string name;
  Index offset = 0;
  Index size = 0;
  double scale = 1.0;  ///< applied when the observation is built (1 for derived blocks)
};

/// The sizes and scales the layout is built from; the defaults are the authors'.
struct ObservationConfig {
  Index n_actions = 12;    ///< joints (G1 legs)
  Index history = 10;      ///< frames in the actor observation
  Index height_rows = 11;  ///< x samples of the height grid (outer index)
  Index height_cols = 7;   ///< y samples of the height grid (inner index)
  double command_lin_vel_scale = 2.0;
  double command_yaw_rate_scale = 0.25;
  double ang_vel_scale = 0.25;
  double gravity_scale = 1.0;
  double dof_pos_scale = 1.0;
  double dof_vel_scale = 0.05;
  double action_scale = 1.0;   ///< scale of the last action in the frame
  double lin_vel_scale = 2.0;  ///< critic's base linear velocity
  double height_scale = 5.0;
  bool critic_disturbance = true;  ///< the critic sees the disturbance force (3)

  bool operator==(const ObservationConfig& o) const {
    return n_actions == o.n_actions && history == o.history && height_rows == o.height_rows &&
           height_cols == o.height_cols && command_lin_vel_scale == o.command_lin_vel_scale &&
           command_yaw_rate_scale == o.command_yaw_rate_scale && ang_vel_scale == o.ang_vel_scale &&
           gravity_scale == o.gravity_scale && dof_pos_scale == o.dof_pos_scale &&
           dof_vel_scale == o.dof_vel_scale && action_scale == o.action_scale &&
           lin_vel_scale == o.lin_vel_scale && height_scale == o.height_scale &&
           critic_disturbance == o.critic_disturbance;
  }
};

inline Status validate(const ObservationConfig& c) {
  auto bad = [](const char* name, Index v) {
    return make_error(ErrorCode::OutOfRange, name, "in [1, 4096]", std::to_string(v));
  };
  if (c.n_actions < 1 || c.n_actions > 4096) return bad("n_actions", c.n_actions);
  if (c.history < 1 || c.history > 4096) return bad("history", c.history);
  if (c.height_rows < 1 || c.height_rows > 4096) return bad("height_rows", c.height_rows);
  if (c.height_cols < 1 || c.height_cols > 4096) return bad("height_cols", c.height_cols);
  return {};
}

/// Size of the frame o_t: command (3), angular velocity (3), gravity (3), then dof_pos, dof_vel
/// and last_action (n_actions each). `make_observation_layout` lays out the same terms.
constexpr Index frame_size_of(const ObservationConfig& c) noexcept {
  return 9 + 3 * c.n_actions;
}

/// Offsets and sizes of every observation vector CMoE uses.
struct ObservationLayout {
  ObservationConfig config;
  std::vector<ObsTerm> frame;        ///< o_t
  std::vector<ObsTerm> actor;        ///< "history", "heights"
  std::vector<ObsTerm> critic;       ///< "frame", "base_lin_vel", ["disturbance_force"], "heights"
  Index frame_size = 0;              ///< 45
  Index command_size = 0;            ///< 3: the command terms at the front of the frame
  Index history_size = 0;            ///< history x frame_size (450)
  Index n_heights = 0;               ///< 77
  Index heights_offset = 0;          ///< in the actor observation (450)
  Index actor_size = 0;              ///< 527
  Index critic_size = 0;             ///< 128
  Index critic_velocity_offset = 0;  ///< v target: critic[45:48]
  Index critic_heights_offset = 0;   ///< 51
  Index next_target_offset = 0;      ///< next_critic[3:48]
  Index next_target_size = 0;        ///< 45

  /// The offset of a named term in `terms`, or -1.
  static Index offset_of(const std::vector<ObsTerm>& terms, const std::string& name) {
    for (const auto& t : terms)
      if (t.name == name) return t.offset;
    return -1;
  }
};

/// Builds the layout of `c` (see the file comment for the order).
inline ObservationLayout make_observation_layout(const ObservationConfig& c = {}) {
  ObservationLayout L;
  L.config = c;
  Index at = 0;
  auto add = [&at](std::vector<ObsTerm>& list, std::string name, Index size, double scale) {
    list.push_back(ObsTerm{std::move(name), at, size, scale});
    at += size;
  };
  add(L.frame, "command_lin_vel", 2, c.command_lin_vel_scale);
  add(L.frame, "command_yaw_rate", 1, c.command_yaw_rate_scale);
  L.command_size = at;
  add(L.frame, "base_ang_vel", 3, c.ang_vel_scale);
  add(L.frame, "projected_gravity", 3, c.gravity_scale);
  add(L.frame, "dof_pos", c.n_actions, c.dof_pos_scale);
  add(L.frame, "dof_vel", c.n_actions, c.dof_vel_scale);
  add(L.frame, "last_action", c.n_actions, c.action_scale);
  L.frame_size = at;

  L.n_heights = c.height_rows * c.height_cols;
  L.history_size = c.history * L.frame_size;
  at = 0;
  add(L.actor, "history", L.history_size, 1.0);
  L.heights_offset = at;
  add(L.actor, "heights", L.n_heights, c.height_scale);
  L.actor_size = at;

  at = 0;
  add(L.critic, "frame", L.frame_size, 1.0);
  L.critic_velocity_offset = at;
  add(L.critic, "base_lin_vel", 3, c.lin_vel_scale);
  if (c.critic_disturbance) add(L.critic, "disturbance_force", 3, 1.0);
  L.critic_heights_offset = at;
  add(L.critic, "heights", L.n_heights, c.height_scale);
  L.critic_size = at;

  // the authors' next-observation target: everything after the command up to and including
  // the velocity
  L.next_target_offset = L.command_size;
  L.next_target_size = L.critic_velocity_offset + 3 - L.command_size;
  return L;
}

/// Per-element scales of the frame (frame_size): the vector a raw frame is multiplied by.
inline Vector<double> frame_scales(const ObservationLayout& L) {
  Vector<double> s(L.frame_size);
  for (const auto& t : L.frame) s.segment(t.offset, t.size).setConstant(t.scale);
  return s;
}

/// The layout of the policy input [o_t, v̂, z_H, heights, (z_E)].
inline std::vector<ObsTerm> policy_input_terms(const ObservationLayout& L, Index n_velocity,
                                               Index n_state_latent, Index n_terrain_latent) {
  std::vector<ObsTerm> t;
  Index at = 0;
  auto add = [&](const char* name, Index size) {
    t.push_back(ObsTerm{name, at, size, 1.0});
    at += size;
  };
  add("frame", L.frame_size);
  add("velocity_estimate", n_velocity);
  add("state_latent", n_state_latent);
  add("heights", L.n_heights);
  if (n_terrain_latent > 0) add("terrain_latent", n_terrain_latent);
  return t;
}

/// Total size of a term list.
inline Index terms_size(const std::vector<ObsTerm>& t) {
  return t.empty() ? 0 : t.back().offset + t.back().size;
}

}  // namespace cmoe
