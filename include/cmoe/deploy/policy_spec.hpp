// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// What a trained policy expects of the robot it runs on, in one value that travels with the
/// weights (a model file's "spec"): the joints in the policy's order with their names, default
/// positions, limits and PD gains, the action scale and clip, the policy period, the
/// observation's terms, scales, history and clip, and the height grid's geometry, frame and
/// order. Deployment builds its observation from this and nothing else, so a deploy config can
/// not drift from the training one (a waist scale of 0.35 in deployment against 0.55 in training
/// is a classic).
///
///   robot          RobotDescription: joints (name, lower, upper, velocity / effort limits,
///                  default_position, kp, kd) in the policy's order, action_scale (q* = q0 +
///                  scale a), action_clip (a clipped to +-clip before use and before it is fed
///                  back), sim_dt x decimation = the policy period
///   observation    ObservationConfig: frame terms and scales, history length, grid rows x cols
///                  (policy/observation.hpp lays out the 45-value frame and the 527-value actor
///                  observation)
///   map            ElevationMapConfig: the grid's geometry in the robot's heading frame
///                  (x_min, y_min, dx, dy), x outer (index ix cols + iy), the height frame
///                  (absolute terrain z, the authors' code, or legged_gym's relative form)
///   observation_clip  the actor observation is clipped to +-this (the authors' 100)

#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/policy/observation.hpp"
#include "cmoe/robot/description.hpp"
#include "cmoe/terrain/elevation_map.hpp"

#include <cmath>   // isfinite
#include <string>  // string, to_string

namespace cmoe {

struct PolicySpec {
  RobotDescription robot = g1_description();
  ObservationConfig observation;
  ElevationMapConfig map;
  double observation_clip = 100.0;

  Index n_joints() const noexcept { return robot.n_joints(); }
  double policy_dt() const noexcept { return robot.policy_dt(); }
};

/// The spec of a policy trained with the paper's defaults on the G1 description.
inline PolicySpec paper_policy_spec() { return PolicySpec{}; }

/// Checks the spec on its own: the robot description, the observation config, the map, and that
/// they agree (as many actions as joints, the map's grid the observation's).
inline Status validate(const PolicySpec& s) {
  if (Status st = validate(s.robot); !st) return st;
  if (Status st = validate(s.observation); !st) return st;
  if (Status st = validate(s.map); !st) return st;
  if (s.observation.n_actions != s.robot.n_joints())
    return make_error(ErrorCode::ShapeMismatch, "observation/n_actions", "the robot's joints (" + std::to_string(s.robot.n_joints()) + ")",
                      std::to_string(s.observation.n_actions));
  if (s.map.rows != s.observation.height_rows || s.map.cols != s.observation.height_cols)
    return make_error(ErrorCode::ShapeMismatch, "map", "the observation's grid " + std::to_string(s.observation.height_rows) + " x " +
                                                           std::to_string(s.observation.height_cols),
                      std::to_string(s.map.rows) + " x " + std::to_string(s.map.cols));
  if (!(s.observation_clip > 0 && std::isfinite(s.observation_clip)))
    return make_error(ErrorCode::OutOfRange, "observation_clip", "> 0 and finite", std::to_string(s.observation_clip));
  if (!(s.robot.action_clip > 0 && std::isfinite(s.robot.action_clip)))
    return make_error(ErrorCode::OutOfRange, "robot/action_clip", "> 0 and finite", std::to_string(s.robot.action_clip));
  return {};
}

}  // namespace cmoe
